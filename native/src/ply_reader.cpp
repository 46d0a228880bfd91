#include "flatfit/ply_reader.h"

#include <algorithm>
#include <charconv>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "text_tokens.h"

namespace flatfit {
namespace {

using tokens::parseInteger;
using tokens::parseReal;
using tokens::quoted;
using tokens::splitWords;

enum class Scalar { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

struct ScalarName {
  const char* name;
  Scalar type;
};
constexpr ScalarName kScalarNames[] = {
    {"char", Scalar::Int8},      {"int8", Scalar::Int8},       {"uchar", Scalar::UInt8},
    {"uint8", Scalar::UInt8},    {"short", Scalar::Int16},     {"int16", Scalar::Int16},
    {"ushort", Scalar::UInt16},  {"uint16", Scalar::UInt16},   {"int", Scalar::Int32},
    {"int32", Scalar::Int32},    {"uint", Scalar::UInt32},     {"uint32", Scalar::UInt32},
    {"float", Scalar::Float32},  {"float32", Scalar::Float32}, {"double", Scalar::Float64},
    {"float64", Scalar::Float64}};

int sizeOf(Scalar t) {
  switch (t) {
    case Scalar::Int8:
    case Scalar::UInt8:
      return 1;
    case Scalar::Int16:
    case Scalar::UInt16:
      return 2;
    case Scalar::Int32:
    case Scalar::UInt32:
    case Scalar::Float32:
      return 4;
    case Scalar::Float64:
      return 8;
  }
  return 8;
}

bool isInteger(Scalar t) { return t != Scalar::Float32 && t != Scalar::Float64; }

// Value range of an integer type, for ASCII values.
void integerRange(Scalar t, long long& lo, long long& hi) {
  switch (t) {
    case Scalar::Int8:
      lo = -128;
      hi = 127;
      return;
    case Scalar::UInt8:
      lo = 0;
      hi = 255;
      return;
    case Scalar::Int16:
      lo = -32768;
      hi = 32767;
      return;
    case Scalar::UInt16:
      lo = 0;
      hi = 65535;
      return;
    case Scalar::Int32:
      lo = INT32_MIN;
      hi = INT32_MAX;
      return;
    default:
      lo = 0;
      hi = UINT32_MAX;
      return;
  }
}

const char* typeName(Scalar t) {
  for (const auto& s : kScalarNames)
    if (s.type == t) return s.name;
  return "?";
}

struct Property {
  std::string name;
  Scalar type = Scalar::Float32;  // the value type; the item type of a list
  bool isList = false;
  Scalar countType = Scalar::UInt8;  // lists only
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
  int line = 0;  // header line of its "element" keyword
};

enum class Format { Ascii, BinaryLittle, BinaryBig };

struct Header {
  Format format = Format::Ascii;
  std::vector<Element> elements;
  std::size_t bodyStart = 0;  // byte offset just after the end_header line
  int bodyLine = 0;           // line number of the first body line
};

[[noreturn]] void fail(const std::string& file, const std::string& where, const std::string& what) {
  throw std::runtime_error("cannot read '" + file + "': " + where + ": " + what);
}

std::string lineAt(int line) { return "line " + std::to_string(line); }
std::string byteAt(std::size_t byte) { return "byte " + std::to_string(byte); }

bool scalarType(std::string_view word, Scalar& t) {
  for (const auto& s : kScalarNames)
    if (word == s.name) {
      t = s.type;
      return true;
    }
  return false;
}

Header parseHeader(std::string_view bytes, const std::string& file) {
  const bool magic =
      bytes.substr(0, 3) == "ply" &&
      (bytes.size() == 3 || bytes[3] == '\n' || (bytes[3] == '\r' && bytes.substr(4, 1) == "\n"));
  if (!magic) fail(file, "line 1", "not a PLY file (it must start with a line 'ply')");
  Header h;
  bool haveFormat = false;
  std::size_t pos = bytes.find('\n');
  pos = pos == std::string_view::npos ? bytes.size() : pos + 1;
  int line = 1;
  auto badType = [&](std::string_view word) {
    fail(
        file, lineAt(line),
        "unknown property type " + quoted(word) +
            " (PLY types: char, uchar, short, ushort, int, uint, float, double, int8 ... float64)");
  };
  for (;;) {
    if (pos >= bytes.size())
      fail(file, lineAt(line),
           "the PLY header is incomplete (no end_header line): the file is truncated or not a PLY "
           "file");
    const std::size_t nl = bytes.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? bytes.size() : nl;
    std::string_view text = bytes.substr(pos, end - pos);
    ++line;
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    for (std::size_t k = 0; k < text.size(); ++k) {
      const unsigned char c = static_cast<unsigned char>(text[k]);
      if ((c < 0x20 && c != '\t') || c == 0x7f)
        fail(file, lineAt(line),
             "the header has " + quoted(text.substr(k, 1)) + " at byte " + std::to_string(pos + k) +
                 " (a PLY header is text): the file is damaged");
    }
    pos = nl == std::string_view::npos ? bytes.size() : nl + 1;
    std::vector<std::string_view> words;
    splitWords(text, words);
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    const std::string_view key = words[0];
    if (key == "format") {
      if (haveFormat) fail(file, lineAt(line), "a second format line");
      if (words.size() != 3)
        fail(file, lineAt(line),
             "a format line is 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      if (words[1] == "ascii")
        h.format = Format::Ascii;
      else if (words[1] == "binary_little_endian")
        h.format = Format::BinaryLittle;
      else if (words[1] == "binary_big_endian")
        h.format = Format::BinaryBig;
      else
        fail(file, lineAt(line),
             "unknown format " + quoted(words[1]) +
                 " (ascii, binary_little_endian or binary_big_endian)");
      haveFormat = true;
    } else if (key == "element") {
      if (words.size() != 3) fail(file, lineAt(line), "an element line is 'element NAME COUNT'");
      Element e;
      e.name = std::string(words[1]);
      e.line = line;
      const std::string_view n = words[2];
      if (n[0] == '-')
        fail(file, lineAt(line), "the '" + e.name + "' count " + quoted(n) + " is negative");
      const auto r = std::from_chars(n.data(), n.data() + n.size(), e.count);
      if (r.ptr != n.data() + n.size() || r.ec == std::errc::invalid_argument)
        fail(file, lineAt(line),
             "the '" + e.name + "' count " + quoted(n) + " is not a whole number");
      if (r.ec != std::errc())
        fail(file, lineAt(line), "the '" + e.name + "' count " + quoted(n) + " is too large");
      for (const Element& other : h.elements)
        if (other.name == e.name && (e.name == "vertex" || e.name == "face"))
          fail(file, lineAt(line),
               "a second '" + e.name + "' element (the first is on line " +
                   std::to_string(other.line) + ")");
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (h.elements.empty()) fail(file, lineAt(line), "a property line before any element line");
      Property p;
      if (words.size() == 5 && words[1] == "list") {
        p.isList = true;
        if (!scalarType(words[2], p.countType)) badType(words[2]);
        if (!scalarType(words[3], p.type)) badType(words[3]);
        if (!isInteger(p.countType))
          fail(file, lineAt(line),
               "the list length type " + quoted(words[2]) + " is not an integer type");
        p.name = std::string(words[4]);
      } else if (words.size() == 3 && words[1] != "list") {
        if (!scalarType(words[1], p.type)) badType(words[1]);
        p.name = std::string(words[2]);
      } else {
        fail(file, lineAt(line),
             "a property line is 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'");
      }
      h.elements.back().properties.push_back(std::move(p));
    } else if (key == "end_header") {
      if (words.size() != 1) fail(file, lineAt(line), "text after end_header");
      break;
    } else {
      fail(file, lineAt(line),
           "unknown header keyword " + quoted(key) +
               " (a PLY header has format, element, property, comment, "
               "obj_info and end_header lines)");
    }
  }
  if (!haveFormat)
    fail(file, lineAt(line),
         "the header has no format line (e.g. 'format binary_little_endian 1.0')");
  h.bodyStart = pos;
  h.bodyLine = line + 1;
  return h;
}

// Which element is being read, for messages: "vertex 5 of 10".
struct ItemName {
  const Element* element = nullptr;
  std::uint64_t index = 0;
  std::string text() const {
    return "'" + element->name + "' element " + std::to_string(index) + " of " +
           std::to_string(element->count);
  }
};

// ASCII body: one element per line, values separated by blanks.
class AsciiBody {
 public:
  AsciiBody(std::string_view bytes, const Header& h, const std::string& file)
      : p_(bytes.data() + h.bodyStart),
        end_(bytes.data() + bytes.size()),
        line_(h.bodyLine),
        file_(file) {}

  void beginItem(const Element& e, std::uint64_t i) {
    item_ = {&e, i};
    while (p_ != end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r' || *p_ == '\n')) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
    if (p_ == end_)
      fail(file_, lineAt(line_), "the file ends before " + item_.text() + " (it is truncated)");
  }
  void endItem() {
    skipBlanks();
    if (p_ != end_ && *p_ != '\n')
      fail(file_, where(),
           "more values than the " + std::to_string(item_.element->properties.size()) +
               " properties of " + item_.text() + " (" + quoted(word()) + ")");
  }
  double real(Scalar t) {
    const std::string_view tok = word();
    if (isInteger(t)) return static_cast<double>(integerToken(tok, t));
    if (t == Scalar::Float32) {
      float f = 0;
      if (!parseReal(tok, f)) notANumber(tok, t);
      return f;
    }
    double d = 0;
    if (!parseReal(tok, d)) notANumber(tok, t);
    return d;
  }
  long long integer(Scalar t) { return integerToken(word(), t); }
  void skipScalar(Scalar t) { (void)real(t); }
  void skipList(Scalar countType, Scalar type) {
    const long long n = integer(countType);
    if (n < 0)
      fail(file_, where(), "a negative list length " + std::to_string(n) + " in " + item_.text());
    for (long long k = 0; k < n; ++k) skipScalar(type);
  }
  std::string where() const { return lineAt(line_); }
  const ItemName& item() const { return item_; }

 private:
  void skipBlanks() {
    while (p_ != end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r')) ++p_;
  }
  std::string_view word() {
    skipBlanks();
    if (p_ == end_ || *p_ == '\n')
      fail(file_, where(),
           "the line ends early: " + item_.text() + " has " +
               std::to_string(item_.element->properties.size()) +
               " properties (an ASCII PLY has one element per line)");
    const char* start = p_;
    while (p_ != end_ && *p_ != ' ' && *p_ != '\t' && *p_ != '\r' && *p_ != '\n') ++p_;
    return std::string_view(start, static_cast<std::size_t>(p_ - start));
  }
  long long integerToken(std::string_view tok, Scalar t) {
    long long v = 0, lo = 0, hi = 0;
    if (!parseInteger(tok, v)) notANumber(tok, t);
    integerRange(t, lo, hi);
    if (v < lo || v > hi)
      fail(file_, where(),
           std::to_string(v) + " is outside the range of its type " + typeName(t) + " in " +
               item_.text());
    return v;
  }
  [[noreturn]] void notANumber(std::string_view tok, Scalar t) {
    fail(file_, where(),
         quoted(tok) + " is not " + (isInteger(t) ? "an integer (" : "a number (") + typeName(t) +
             ") in " + item_.text());
  }

  const char* p_;
  const char* end_;
  int line_;
  const std::string& file_;
  ItemName item_;
};

// Binary body, either byte order; every read is bounds-checked.
class BinaryBody {
 public:
  BinaryBody(std::string_view bytes, const Header& h, const std::string& file)
      : data_(reinterpret_cast<const unsigned char*>(bytes.data())),
        size_(bytes.size()),
        pos_(h.bodyStart),
        file_(file) {
    const std::uint16_t one = 1;
    unsigned char first = 0;
    std::memcpy(&first, &one, 1);
    swap_ = (h.format == Format::BinaryLittle) != (first == 1);
  }

  void beginItem(const Element& e, std::uint64_t i) {
    item_ = {&e, i};
    itemStart_ = pos_;
  }
  void endItem() {}
  double real(Scalar t) {
    switch (t) {
      case Scalar::Float32:
        return raw<float>();
      case Scalar::Float64:
        return raw<double>();
      default:
        return static_cast<double>(integer(t));
    }
  }
  long long integer(Scalar t) {
    switch (t) {
      case Scalar::Int8:
        return raw<std::int8_t>();
      case Scalar::UInt8:
        return raw<std::uint8_t>();
      case Scalar::Int16:
        return raw<std::int16_t>();
      case Scalar::UInt16:
        return raw<std::uint16_t>();
      case Scalar::Int32:
        return raw<std::int32_t>();
      case Scalar::UInt32:
        return raw<std::uint32_t>();
      default:
        break;
    }
    fail(file_, where(),
         "a floating-point value where an integer is needed");  // excluded by the header checks
  }
  void skipScalar(Scalar t) { advance(static_cast<std::uint64_t>(sizeOf(t))); }
  void skipList(Scalar countType, Scalar type) {
    const long long n = integer(countType);
    if (n < 0)
      fail(file_, where(), "a negative list length " + std::to_string(n) + " in " + item_.text());
    advance(static_cast<std::uint64_t>(n) * static_cast<std::uint64_t>(sizeOf(type)));
  }
  // Fails unless n more bytes are there.
  void need(std::uint64_t n) const {
    if (n > size_ - pos_)
      fail(file_, byteAt(pos_),
           "the file ends inside " + item_.text() + " (it is truncated: " +
               std::to_string(size_ - pos_) + " bytes left, " + std::to_string(n) + " needed)");
  }
  std::string where() const { return byteAt(itemStart_); }
  const ItemName& item() const { return item_; }

 private:
  void advance(std::uint64_t n) {
    need(n);
    pos_ += static_cast<std::size_t>(n);
  }
  template <class T>
  T raw() {
    need(sizeof(T));
    unsigned char b[sizeof(T)];
    std::memcpy(b, data_ + pos_, sizeof(T));
    if (swap_) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }

  const unsigned char* data_;
  std::size_t size_, pos_, itemStart_ = 0;
  bool swap_ = false;
  const std::string& file_;
  ItemName item_;
};

// What the reader keeps: x, y, z of the vertex element, the index list of the face element.
struct Layout {
  const Element* vertex = nullptr;
  std::vector<int> xyz;  // per vertex property: 0, 1, 2 for x, y, z; -1 to skip
  const Element* face = nullptr;
  int faceList = -1;  // index of the vertex_indices property in the face element
};

Layout findLayout(const Header& h, const std::string& file) {
  Layout l;
  for (const Element& e : h.elements) {
    if (e.name == "vertex") l.vertex = &e;
    if (e.name == "face") l.face = &e;
  }
  if (!l.vertex) fail(file, lineAt(h.bodyLine - 1), "the header has no 'vertex' element");
  l.xyz.assign(l.vertex->properties.size(), -1);
  int found[3] = {-1, -1, -1};
  for (std::size_t k = 0; k < l.vertex->properties.size(); ++k) {
    const Property& p = l.vertex->properties[k];
    const int axis = p.name == "x" ? 0 : p.name == "y" ? 1 : p.name == "z" ? 2 : -1;
    if (axis < 0) continue;
    if (p.isList)
      fail(file, lineAt(l.vertex->line),
           "the vertex property '" + p.name + "' is a list, not a number");
    if (found[axis] >= 0)
      fail(file, lineAt(l.vertex->line), "the vertex element has two '" + p.name + "' properties");
    found[axis] = static_cast<int>(k);
    l.xyz[k] = axis;
  }
  for (int axis = 0; axis < 3; ++axis)
    if (found[axis] < 0)
      fail(file, lineAt(l.vertex->line),
           std::string("the vertex element has no '") + "xyz"[axis] + "' property");
  if (l.vertex->count > static_cast<std::uint64_t>(INT_MAX))
    fail(file, lineAt(l.vertex->line), "more than " + std::to_string(INT_MAX) + " vertices");
  if (l.face) {
    for (std::size_t k = 0; k < l.face->properties.size(); ++k) {
      const Property& p = l.face->properties[k];
      if (p.name != "vertex_indices" && p.name != "vertex_index") continue;
      if (!p.isList)
        fail(file, lineAt(l.face->line), "the face property '" + p.name + "' is not a list");
      if (!isInteger(p.type))
        fail(file, lineAt(l.face->line),
             "the face list '" + p.name + "' holds " + typeName(p.type) +
                 " values; vertex indices must be integers");
      if (l.faceList >= 0)
        fail(file, lineAt(l.face->line), "the face element has two vertex index lists");
      l.faceList = static_cast<int>(k);
    }
    if (l.faceList < 0 && l.face->count > 0)
      fail(file, lineAt(l.face->line), "the face element has no 'vertex_indices' list property");
    if (l.face->count > static_cast<std::uint64_t>(INT_MAX))
      fail(file, lineAt(l.face->line), "more than " + std::to_string(INT_MAX) + " faces");
  }
  return l;
}

// Refuses counts the body cannot hold, before anything is allocated: each element needs at least
// its fixed-size properties (binary) or one value and a separator per property (ASCII).
void checkCounts(const Header& h, std::size_t fileSize, const std::string& file) {
  const std::uint64_t body = fileSize - h.bodyStart;
  const std::uint64_t room =
      body + (h.format == Format::Ascii ? 1 : 0);  // the last newline may be missing
  std::uint64_t used = 0;
  for (const Element& e : h.elements) {
    std::uint64_t per = 0;
    for (const Property& p : e.properties)
      per += h.format == Format::Ascii
                 ? 2
                 : static_cast<std::uint64_t>(sizeOf(p.isList ? p.countType : p.type));
    if (per == 0 || e.count == 0) continue;
    const std::uint64_t fits = (room - used) / per;
    if (e.count > fits)
      fail(file, lineAt(e.line),
           "the header promises " + std::to_string(e.count) + " '" + e.name +
               "' elements, but the " + std::to_string(body) +
               " bytes after the header can hold at most " + std::to_string(fits) +
               ": the file is truncated or its header is wrong");
    used += e.count * per;
  }
}

template <class Body>
void readBody(Body& in, const Header& h, const Layout& l, PolygonSoup& soup,
              const std::string& file) {
  const long long numVertices = static_cast<long long>(l.vertex->count);
  for (const Element& e : h.elements) {
    if (e.properties.empty()) continue;  // nothing to read, whatever the count
    const bool isVertex = &e == l.vertex, isFace = &e == l.face;
    for (std::uint64_t i = 0; i < e.count; ++i) {
      in.beginItem(e, i);
      Eigen::Vector3d p(0, 0, 0);
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const Property& prop = e.properties[k];
        if (isVertex && l.xyz[k] >= 0) {
          p[l.xyz[k]] = in.real(prop.type);
        } else if (isFace && static_cast<int>(k) == l.faceList) {
          const long long n = in.integer(prop.countType);
          if (n < 3)
            fail(file, in.where(),
                 in.item().text() + " has " + std::to_string(n) +
                     " corners; a face needs at least three");
          if constexpr (std::is_same_v<Body, BinaryBody>)
            in.need(static_cast<std::uint64_t>(n) * static_cast<std::uint64_t>(sizeOf(prop.type)));
          for (long long c = 0; c < n; ++c) {
            const long long v = in.integer(prop.type);
            if (v < 0 || v >= numVertices)
              fail(file, in.where(),
                   in.item().text() + ": vertex index " + std::to_string(v) + " is outside 0.." +
                       std::to_string(numVertices - 1) + " (the file has " +
                       std::to_string(numVertices) + " vertices)");
            soup.corners.push_back(static_cast<int>(v));
          }
          if (soup.corners.size() > static_cast<std::size_t>(INT_MAX))
            fail(file, in.where(), "more than " + std::to_string(INT_MAX) + " face corners");
          soup.faceStart.push_back(static_cast<int>(soup.corners.size()));
        } else if (prop.isList) {
          in.skipList(prop.countType, prop.type);
        } else {
          in.skipScalar(prop.type);
        }
      }
      in.endItem();
      if (isVertex) soup.points.push_back(p);
    }
  }
}

}  // namespace

PolygonSoup readPly(std::string_view bytes, const std::string& file) {
  const Header h = parseHeader(bytes, file);
  checkCounts(h, bytes.size(), file);
  const Layout l = findLayout(h, file);
  PolygonSoup soup;
  soup.points.reserve(static_cast<std::size_t>(l.vertex->count));  // bounded by the file size now
  if (l.face) soup.faceStart.reserve(static_cast<std::size_t>(l.face->count) + 1);
  if (h.format == Format::Ascii) {
    AsciiBody in(bytes, h, file);
    readBody(in, h, l, soup, file);
  } else {
    BinaryBody in(bytes, h, file);
    readBody(in, h, l, soup, file);
  }
  return soup;
}

}  // namespace flatfit
