// Token helpers shared by the text file readers (ply_reader.cpp, off_reader.cpp): words of a
// line, exact locale-independent number parsing, and quoting a token for an error message.
// Internal to native/src.
#pragma once

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace flatfit::tokens {

// The words of a line, separated by spaces, tabs or carriage returns, appended to `words`.
inline void splitWords(std::string_view line, std::vector<std::string_view>& words) {
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
}

// A token for a message: quoted, shortened, or named by its first non-text byte.
inline std::string quoted(std::string_view tok) {
  for (unsigned char c : tok)
    if (c < 0x20 || c >= 0x7f) {
      char buf[48];
      std::snprintf(buf, sizeof buf, c == 0 ? "a NUL byte" : "the byte 0x%02x", c);
      return buf;
    }
  if (tok.size() > 24) return "'" + std::string(tok.substr(0, 24)) + "...'";
  return "'" + std::string(tok) + "'";
}

// The whole token as a decimal integer (an optional leading '+').
inline bool parseInteger(std::string_view tok, long long& v) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;
  if (b == e || *b == '+') return false;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

// The whole token as a real, correctly rounded to T (float or double); overflow gives +-Inf and
// underflow 0 or a denormal, as strtod does.
template <class T>
bool parseReal(std::string_view tok, T& v) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;
  if (b == e || *b == '+') return false;
  const auto r = std::from_chars(b, e, v);
  if (r.ptr != e) return false;
  if (r.ec == std::errc::result_out_of_range) {  // 1e400, 1e-400
    const std::string s(b, e);
    if constexpr (sizeof(T) == sizeof(float))
      v = std::strtof(s.c_str(), nullptr);
    else
      v = std::strtod(s.c_str(), nullptr);
    return true;
  }
  return r.ec == std::errc();
}

}  // namespace flatfit::tokens
