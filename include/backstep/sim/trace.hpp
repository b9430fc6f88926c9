// Where simulated trace rows go, and a CSV file that is never left half-written: rows are
// written to a temporary file beside the target, which replaces the target only on commit().
// A failed run is kept as <stem>.partial.csv with a trailing "# PARTIAL: ..." line.
#pragma once

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

namespace backstep::sim {

/// Receives one header and then rows of exactly as many values.
class TraceSink {
 public:
  virtual ~TraceSink() = default;
  virtual void header(const std::vector<std::string>& columns) = 0;
  virtual void row(const std::vector<double>& values) = 0;
};

/// Keeps rows in memory (tests, studies).
class MemoryTrace final : public TraceSink {
 public:
  void header(const std::vector<std::string>& columns) override { columns_ = columns; }
  void row(const std::vector<double>& values) override { rows_.push_back(values); }
  const std::vector<std::string>& columns() const { return columns_; }
  const std::vector<std::vector<double>>& rows() const { return rows_; }
  /// Index of a column by name; throws std::out_of_range if absent.
  std::size_t column(const std::string& name) const {
    for (std::size_t i = 0; i < columns_.size(); ++i)
      if (columns_[i] == name) return i;
    throw std::out_of_range("no column named " + name);
  }

 private:
  std::vector<std::string> columns_;
  std::vector<std::vector<double>> rows_;
};

/// CSV trace written atomically. Construction fails (std::runtime_error naming the path) when
/// the folder does not exist or is not writable; nothing is created then.
class CsvTraceFile final : public TraceSink {
 public:
  explicit CsvTraceFile(std::filesystem::path target) : target_(std::move(target)) {
    namespace fs = std::filesystem;
    const fs::path folder = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(folder, ec))
      throw std::runtime_error("output folder '" + folder.string() + "' does not exist");
    if (::access(folder.c_str(), W_OK) != 0)
      throw std::runtime_error("output folder '" + folder.string() + "' is not writable");
    if (fs::is_directory(target_, ec))
      throw std::runtime_error("output path '" + target_.string() + "' is a folder");
    temporary_ = target_;
    temporary_ += ".tmp." + std::to_string(::getpid());
    file_ = std::fopen(temporary_.c_str(), "w");
    if (file_ == nullptr)
      throw std::runtime_error("cannot create '" + temporary_.string() + "': " + std::strerror(errno));
  }
  CsvTraceFile(const CsvTraceFile&) = delete;
  CsvTraceFile& operator=(const CsvTraceFile&) = delete;
  ~CsvTraceFile() override {
    if (file_ != nullptr) {
      std::fclose(file_);
      std::error_code ec;
      std::filesystem::remove(temporary_, ec);
    }
  }

  void header(const std::vector<std::string>& columns) override {
    columns_ = columns.size();
    for (std::size_t i = 0; i < columns.size(); ++i)
      std::fprintf(file_, "%s%s", i ? "," : "", columns[i].c_str());
    std::fputc('\n', file_);
  }
  void row(const std::vector<double>& values) override {
    if (values.size() != columns_) throw std::logic_error("CsvTraceFile: row width differs from header");
    // The same text as printf("%.12g"), several times faster: CSV formatting otherwise costs
    // a quarter of a 10 s simulation.
    char line[32 * 64];
    char* end = line;
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (end + 32 > line + sizeof line) {
        std::fwrite(line, 1, static_cast<std::size_t>(end - line), file_);
        end = line;
      }
      if (i) *end++ = ',';
      end = std::to_chars(end, end + 31, values[i], std::chars_format::general, 12).ptr;
    }
    *end++ = '\n';
    std::fwrite(line, 1, static_cast<std::size_t>(end - line), file_);
  }

  /// Replaces the target with the complete trace.
  void commit() { finish(target_); }
  /// Keeps what was written as <stem>.partial.csv, ending with "# PARTIAL: <reason>"; returns
  /// that path. The target itself is left untouched.
  std::filesystem::path keep_as_partial(const std::string& reason) {
    std::string line = reason;
    for (char& ch : line)
      if (ch == '\n' || ch == '\r') ch = ' ';
    std::fprintf(file_, "# PARTIAL: %s\n", line.c_str());
    const std::filesystem::path partial = partial_path(target_);
    finish(partial);
    return partial;
  }
  static std::filesystem::path partial_path(const std::filesystem::path& target) {
    std::filesystem::path partial = target;
    partial.replace_filename(target.stem().string() + ".partial" + target.extension().string());
    return partial;
  }

 private:
  void finish(const std::filesystem::path& destination) {
    const bool write_failed = std::ferror(file_) != 0;
    const bool close_failed = std::fclose(file_) != 0;
    file_ = nullptr;
    std::error_code ec;
    if (write_failed || close_failed) {
      std::filesystem::remove(temporary_, ec);
      throw std::runtime_error("writing '" + temporary_.string() + "' failed (disk full?)");
    }
    std::filesystem::rename(temporary_, destination, ec);
    if (ec) {
      std::filesystem::remove(temporary_, ec);
      throw std::runtime_error("cannot move the trace to '" + destination.string() + "': " + ec.message());
    }
  }

  std::filesystem::path target_;
  std::filesystem::path temporary_;
  std::FILE* file_ = nullptr;
  std::size_t columns_ = 0;
};

}  // namespace backstep::sim
