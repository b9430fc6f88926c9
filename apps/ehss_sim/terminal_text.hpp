// Text from the user (flags, file names, scenario keys) echoed on a terminal: control
// characters, bidirectional-text marks and invalid UTF-8 shown escaped, an overlong piece cut in
// its middle.
#pragma once

#include <cstddef>
#include <cstdio>
#include <streambuf>
#include <string>
#include <string_view>

namespace ehss_sim {

/// `text` with every byte a terminal would act on shown as an escape: C0 controls and DEL as
/// \xNN (a newline only where `keep_newlines` allows it), C1 controls and the bidirectional
/// formatting characters (U+061C, U+200E/F, U+202A-E, U+2066-9) as \u{NNNN}, a byte that is
/// not part of valid UTF-8 as \xNN. Text longer than `max_bytes` keeps its head and tail
/// around "... [N bytes not shown] ...".
inline std::string printable(std::string_view text, bool keep_newlines = false, std::size_t max_bytes = 2000) {
  std::string out;
  out.reserve(text.size());
  auto hex = [&out](const char* format, unsigned value) {
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, format, value);
    out += buffer;
  };
  for (std::size_t i = 0; i < text.size();) {
    const auto byte = static_cast<unsigned char>(text[i]);
    if (byte < 0x80) {
      if ((byte < 0x20 && !(byte == '\n' && keep_newlines)) || byte == 0x7f) hex("\\x%02x", byte);
      else out += static_cast<char>(byte);
      ++i;
      continue;
    }
    // A UTF-8 sequence: its length from the lead byte, then the continuation bytes.
    const std::size_t length = byte >= 0xc2 && byte <= 0xdf ? 2 : byte >= 0xe0 && byte <= 0xef ? 3
                               : byte >= 0xf0 && byte <= 0xf4                                   ? 4
                                                                                                : 0;
    unsigned code = length == 2 ? byte & 0x1fu : length == 3 ? byte & 0x0fu : byte & 0x07u;
    bool valid = length != 0 && i + length <= text.size();
    for (std::size_t k = 1; valid && k < length; ++k) {
      const auto next = static_cast<unsigned char>(text[i + k]);
      valid = (next & 0xc0) == 0x80;
      code = (code << 6) | (next & 0x3fu);
    }
    // Overlong forms, surrogates and code points beyond U+10FFFF are not valid UTF-8.
    valid = valid && !(length == 3 && (code < 0x800 || (code >= 0xd800 && code <= 0xdfff))) &&
            !(length == 4 && (code < 0x10000 || code > 0x10ffff));
    if (!valid) {
      hex("\\x%02x", byte);
      ++i;
      continue;
    }
    const bool control = code >= 0x80 && code <= 0x9f;
    const bool bidi = code == 0x061c || code == 0x200e || code == 0x200f || (code >= 0x202a && code <= 0x202e) ||
                      (code >= 0x2066 && code <= 0x2069);
    if (control || bidi) hex("\\u{%04x}", code);
    else out.append(text.substr(i, length));
    i += length;
  }
  if (out.size() <= max_bytes) return out;
  // Cut on character boundaries (the escapes above are ASCII).
  auto boundary = [&out](std::size_t at) {
    while (at > 0 && (static_cast<unsigned char>(out[at]) & 0xc0) == 0x80) --at;
    return at;
  };
  const std::size_t head = boundary(max_bytes * 2 / 3), tail = boundary(out.size() - max_bytes / 3);
  return out.substr(0, head) + " ... [" + std::to_string(tail - head) + " bytes not shown] ... " + out.substr(tail);
}

/// A stream buffer for std::cerr that passes each piece written (std::cerr is unit-buffered:
/// one `<<` at a time) through printable(). A newline at a piece's start or end and a carriage
/// return at its start (a progress line) stay as they are.
class TerminalSafeBuffer final : public std::streambuf {
 public:
  explicit TerminalSafeBuffer(std::streambuf* out) : out_(out) {}

 protected:
  int overflow(int ch) override {
    if (ch != traits_type::eof()) pending_.push_back(static_cast<char>(ch));
    return traits_type::not_eof(ch);
  }
  std::streamsize xsputn(const char* text, std::streamsize count) override {
    pending_.append(text, static_cast<std::size_t>(count));
    return count;
  }
  int sync() override {
    std::string_view piece = pending_;
    std::string shown;
    while (!piece.empty() && (piece.front() == '\n' || piece.front() == '\r')) {
      shown += piece.front();
      piece.remove_prefix(1);
    }
    std::size_t newlines = 0;
    while (!piece.empty() && piece.back() == '\n') ++newlines, piece.remove_suffix(1);
    shown += printable(piece);
    shown.append(newlines, '\n');
    pending_.clear();
    const auto size = static_cast<std::streamsize>(shown.size());
    if (out_->sputn(shown.data(), size) != size) return -1;
    return out_->pubsync();
  }

 private:
  std::streambuf* out_;
  std::string pending_;
};

}  // namespace ehss_sim
