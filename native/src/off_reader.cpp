#include "flatfit/off_reader.h"

#include <charconv>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <vector>

#include "text_tokens.h"

namespace flatfit {
namespace {

using tokens::parseInteger;
using tokens::parseReal;
using tokens::quoted;
using tokens::splitWords;

[[noreturn]] void fail(const std::string& file, int line, const std::string& what) {
  throw std::runtime_error("cannot read '" + file + "': line " + std::to_string(line) + ": " +
                           what);
}

// The significant lines of the file: comments (#) and blank lines dropped, split into words.
class Lines {
 public:
  Lines(std::string_view bytes, const std::string& file) : bytes_(bytes), file_(file) {}

  // The next line with words; false at the end of the file.
  bool next(std::vector<std::string_view>& words) {
    while (pos_ < bytes_.size()) {
      const std::size_t nl = bytes_.find('\n', pos_);
      const std::size_t end = nl == std::string_view::npos ? bytes_.size() : nl;
      std::string_view text = bytes_.substr(pos_, end - pos_);
      ++line_;
      for (std::size_t k = 0; k < text.size(); ++k) {
        const unsigned char c = static_cast<unsigned char>(text[k]);
        if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7f)
          fail(file_, line_,
               "the file has " + quoted(text.substr(k, 1)) + " at byte " +
                   std::to_string(pos_ + k) +
                   " (an OFF file is text): it is damaged or not an OFF file");
      }
      pos_ = nl == std::string_view::npos ? bytes_.size() : nl + 1;
      const std::size_t hash = text.find('#');
      if (hash != std::string_view::npos) text = text.substr(0, hash);
      words.clear();
      splitWords(text, words);
      if (!words.empty()) return true;
    }
    return false;
  }
  int line() const { return line_; }
  std::size_t bytesLeft() const { return bytes_.size() - pos_; }

 private:
  std::string_view bytes_;
  const std::string& file_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

// Extra values after x y z on a vertex line, from the header keyword's prefix.
struct VertexLayout {
  int minValues = 3, maxValues = 3;
  std::string form = "x y z";
};

VertexLayout parseKeyword(std::string_view prefix, std::string_view keyword,
                          const std::string& file, int line) {
  VertexLayout v;
  std::size_t k = 0;
  std::string normal, colour, texture;
  if (prefix.substr(0, 2) == "ST") {
    texture = " s t";
    v.minValues += 2;
    v.maxValues += 2;
    k = 2;
  }
  if (k < prefix.size() && prefix[k] == 'C') {
    colour = " r g b [a]";
    v.minValues += 3;
    v.maxValues += 4;
    ++k;
  }
  if (k < prefix.size() && prefix[k] == 'N') {
    normal = " nx ny nz";
    v.minValues += 3;
    v.maxValues += 3;
    ++k;
  }
  if (k < prefix.size() && (prefix[k] == '4' || prefix[k] == 'n'))
    fail(file, line,
         quoted(keyword) +
             ": 4D and n-dimensional OFF files are not supported; export a plain 3D OFF "
             "(or OBJ, PLY)");
  if (k != prefix.size())
    fail(file, line,
         "not an OFF file: the header keyword is " + quoted(keyword) +
             " (OFF, or a variant such as COFF, NOFF, STOFF)");
  v.form = "x y z" + normal + colour + texture;
  return v;
}

int parseCount(std::string_view tok, const char* what, const std::string& file, int line) {
  long long n = 0;
  if (!parseInteger(tok, n))
    fail(file, line,
         std::string("the ") + what + " count " + quoted(tok) + " is not a whole number");
  if (n < 0)
    fail(file, line, std::string("the ") + what + " count " + std::to_string(n) + " is negative");
  if (n > INT_MAX)
    fail(file, line, std::string("the ") + what + " count " + std::to_string(n) + " is too large");
  return static_cast<int>(n);
}

}  // namespace

PolygonSoup readOff(std::string_view bytes, const std::string& file) {
  Lines lines(bytes, file);
  std::vector<std::string_view> words;
  if (!lines.next(words)) fail(file, 1, "the file is empty (an OFF file starts with a line 'OFF')");

  // Header keyword, possibly followed by the counts on the same line ("OFF 4 2 0", "OFF4 2 0").
  const std::string_view keyword = words[0];
  const std::size_t at = keyword.find("OFF");
  if (at == std::string_view::npos)
    fail(file, lines.line(),
         "not an OFF file: it must start with 'OFF' (or COFF, NOFF, STOFF...), not " +
             quoted(keyword));
  const VertexLayout layout = parseKeyword(keyword.substr(0, at), keyword, file, lines.line());
  std::vector<std::string_view> counts;
  const std::string_view glued = keyword.substr(at + 3);
  if (!glued.empty()) counts.push_back(glued);
  counts.insert(counts.end(), words.begin() + 1, words.end());
  if (!counts.empty() && counts[0] == "BINARY")
    fail(file, lines.line(),
         "binary OFF files are not supported; export it as ASCII OFF (or OBJ, PLY)");
  int countsLine = lines.line();
  if (counts.empty()) {
    if (!lines.next(words))
      fail(file, lines.line(),
           "the file ends before the counts line 'VERTICES FACES EDGES' (it is truncated)");
    counts = words;
    countsLine = lines.line();
  }
  if (counts.size() < 2 || counts.size() > 3)
    fail(file, countsLine,
         "the counts line must be 'VERTICES FACES EDGES' (" + std::to_string(counts.size()) +
             " values)");
  const int numVertices = parseCount(counts[0], "vertex", file, countsLine);
  const int numFaces = parseCount(counts[1], "face", file, countsLine);
  if (counts.size() == 3) (void)parseCount(counts[2], "edge", file, countsLine);

  // Before allocating: the shortest vertex line is "0 0 0\n" (6 bytes), the shortest face
  // "3 0 1 2\n" (8), the very last line may lack its newline.
  const std::uint64_t needed =
      6ull * static_cast<std::uint64_t>(numVertices) + 8ull * static_cast<std::uint64_t>(numFaces);
  const std::uint64_t left = lines.bytesLeft();
  if (needed > left + 1)
    fail(file, countsLine,
         "the header promises " + std::to_string(numVertices) + " vertices and " +
             std::to_string(numFaces) + " faces, which take at least " +
             std::to_string(needed - 1) + " bytes, but only " + std::to_string(left) +
             " bytes follow: the file is truncated or its counts are wrong");

  PolygonSoup soup;
  soup.points.reserve(static_cast<std::size_t>(numVertices));
  soup.faceStart.reserve(static_cast<std::size_t>(numFaces) + 1);
  soup.corners.reserve(3 * static_cast<std::size_t>(numFaces));
  for (int i = 0; i < numVertices; ++i) {
    if (!lines.next(words))
      fail(file, lines.line(),
           "the file ends after " + std::to_string(i) + " of " + std::to_string(numVertices) +
               " vertices (it is truncated)");
    const int n = static_cast<int>(words.size());
    if (n < layout.minValues || n > layout.maxValues)
      fail(file, lines.line(),
           "vertex " + std::to_string(i) + " has " + std::to_string(n) +
               " values; a vertex line of this file is '" + layout.form + "'");
    Eigen::Vector3d p;
    for (int k = 0; k < n; ++k) {
      double x = 0;
      if (!parseReal(words[k], x))
        fail(file, lines.line(),
             quoted(words[k]) + " is not a number (vertex " + std::to_string(i) + ")");
      if (k < 3) p[k] = x;
    }
    soup.points.push_back(p);
  }
  for (int f = 0; f < numFaces; ++f) {
    if (!lines.next(words))
      fail(file, lines.line(),
           "the file ends after " + std::to_string(f) + " of " + std::to_string(numFaces) +
               " faces (it is truncated)");
    long long n = 0;
    if (!parseInteger(words[0], n))
      fail(file, lines.line(),
           "face " + std::to_string(f) + " starts with " + quoted(words[0]) +
               ", not its number of corners (a face line is 'N i0 i1 ... i(N-1)')");
    if (n < 3)
      fail(file, lines.line(),
           "face " + std::to_string(f) + " has " + std::to_string(n) +
               " corners; a face needs at least three");
    const long long listed = static_cast<long long>(words.size()) - 1;
    if (listed < n)
      fail(file, lines.line(),
           "face " + std::to_string(f) + " has " + std::to_string(n) +
               " corners but the line lists " + std::to_string(listed) + " vertex indices");
    if (listed - n > 4)
      fail(file, lines.line(),
           "face " + std::to_string(f) + " has " + std::to_string(listed - n) +
               " values after its " + std::to_string(n) +
               " vertex indices; at most a colour (1, 3 or 4 values) may follow");
    for (long long k = 1; k <= n; ++k) {
      long long v = 0;
      if (!parseInteger(words[k], v))
        fail(file, lines.line(),
             quoted(words[k]) + " is not a vertex index (face " + std::to_string(f) + ")");
      if (v < 0 || v >= numVertices)
        fail(file, lines.line(),
             "face " + std::to_string(f) + ": vertex index " + std::to_string(v) +
                 " is outside 0.." + std::to_string(numVertices - 1) + " (the file has " +
                 std::to_string(numVertices) + " vertices)");
      soup.corners.push_back(static_cast<int>(v));
    }
    for (std::size_t k = static_cast<std::size_t>(n) + 1; k < words.size(); ++k) {
      double c = 0;
      if (!parseReal(words[k], c))
        fail(file, lines.line(),
             quoted(words[k]) + " is not a colour value (face " + std::to_string(f) + ")");
    }
    if (soup.corners.size() > static_cast<std::size_t>(INT_MAX))
      fail(file, lines.line(), "more than " + std::to_string(INT_MAX) + " face corners");
    soup.faceStart.push_back(static_cast<int>(soup.corners.size()));
  }
  return soup;
}

}  // namespace flatfit
