// Where simulated trace rows go, and files that are never left half-written: the text goes to
// a temporary file beside the target, which replaces the target only when complete. A failed
// run is kept as <stem>.partial.csv with a trailing "# PARTIAL: ..." line.
//
// Only regular files are ever replaced. A symbolic link is followed (the temporary goes beside
// the link's final target, which is replaced; the link stays a link); a folder, device, FIFO
// or socket is refused, so `--out /dev/null` can never turn /dev/null into a regular file.
#pragma once

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <linux/magic.h>
#include <sys/stat.h>
#include <sys/vfs.h>
#include <unistd.h>
namespace backstep::sim {

// ---- Stop requests (signals) -------------------------------------------------------------

namespace detail {
// A lock-free atomic rather than a volatile sig_atomic_t: it is set in a signal handler and
// read by every thread of a study, and only a lock-free atomic is safe for both.
static_assert(std::atomic<int>::is_always_lock_free);
inline std::atomic<int> stop_signal_number{0};
}  // namespace detail

/// Asks every running simulation writing to a CsvTraceFile to stop at its next row.
/// Async-signal-safe: meant to be called from a signal handler.
inline void request_stop(int signal_number) noexcept {
  detail::stop_signal_number.store(signal_number, std::memory_order_relaxed);
}
/// The signal passed to request_stop(), or 0.
inline int stop_signal() noexcept { return detail::stop_signal_number.load(std::memory_order_relaxed); }

inline std::string signal_name(int signal_number) {
  switch (signal_number) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    default: return "signal " + std::to_string(signal_number);
  }
}

/// Thrown by a sink's row() once a stop was requested; simulate() reports it as the failure.
class StopRequested : public std::runtime_error {
 public:
  explicit StopRequested(int signal_number)
      : std::runtime_error("interrupted by " + signal_name(signal_number)) {}
};

// ---- Sinks ----------------------------------------------------------------------------------

/// Receives one header and then rows of exactly as many values.
class TraceSink {
 public:
  virtual ~TraceSink() = default;
  virtual void header(const std::vector<std::string>& columns) = 0;
  virtual void row(const std::vector<double>& values) = 0;
  /// Called between rows as well (a sampled run: before every sample), so that a stop request
  /// is acted on within a sample, not an output step; throws to stop the run.
  virtual void poll() {}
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

// ---- Output paths ---------------------------------------------------------------------------

/// The file a write to `path` should replace: symbolic links are followed (a relative link
/// against its own folder, at most 40 of them) to a regular file or to a name that does not
/// exist yet (a dangling link's target is created, as a shell's `>` would). Throws
/// std::runtime_error naming `path` when it is, or leads to, a folder, device, FIFO, socket or
/// anything else that is not a regular file: those are never replaced.
inline std::filesystem::path resolve_output_path(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  auto name = [&path](const fs::path& p) {
    return p == path ? "'" + path.string() + "'" : "'" + path.string() + "' (a link to '" + p.string() + "')";
  };
  auto refuse_unless_regular = [&name](const fs::path& p, const struct stat& st) {
    if (S_ISDIR(st.st_mode)) throw std::runtime_error(name(p) + " is a folder");
    if (!S_ISREG(st.st_mode))
      throw std::runtime_error(name(p) + " is not a regular file (a device, FIFO or socket); "
                               "only regular files are written");
  };
  fs::path p = path;
  for (int links = 0;; ++links) {
    struct stat st {};
    if (::lstat(p.c_str(), &st) != 0) {
      if (errno == ENOENT) return p;  // a new file
      throw std::runtime_error("cannot inspect " + name(p) + ": " + std::strerror(errno));
    }
    if (!S_ISLNK(st.st_mode)) {
      refuse_unless_regular(p, st);
      return p;
    }
    // /dev/stdout, /dev/fd/N, /proc/<pid>/fd/N stand for open files, not names: following one
    // by name to a regular file and replacing that would cut it off from whoever holds it open
    // (a shell's redirection would lose everything written after).
    struct statfs folder {};
    if (::statfs(p.parent_path().empty() ? "." : p.parent_path().c_str(), &folder) == 0 &&
        folder.f_type == PROC_SUPER_MAGIC)
      throw std::runtime_error(name(p) + " stands for an open file (like /dev/stdout), not a file name; "
                               "only regular files are written");
    // What the link finally designates, as the kernel sees it.
    struct stat designated {};
    if (::stat(p.c_str(), &designated) == 0) refuse_unless_regular(p, designated);
    if (links == 40) throw std::runtime_error(name(p) + ": too many levels of symbolic links");
    std::error_code ec;
    const fs::path link = fs::read_symlink(p, ec);
    if (ec) throw std::runtime_error("cannot read the link " + name(p) + ": " + ec.message());
    p = link.is_absolute() ? link : p.parent_path() / link;
  }
}

/// Throws std::runtime_error unless a file could be created or replaced at `path`: its folder
/// exists and is writable and `path` is not (and does not lead to) a non-regular file.
inline std::filesystem::path check_output_path(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  const fs::path resolved = resolve_output_path(path);
  const fs::path folder = resolved.has_parent_path() ? resolved.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw std::runtime_error("output folder '" + folder.string() + "' does not exist");
  if (::access(folder.c_str(), W_OK) != 0)
    throw std::runtime_error("output folder '" + folder.string() + "' is not writable");
  return resolved;
}

// ---- Atomic files ---------------------------------------------------------------------------

/// Text written to `<target>.tmp.<pid>` beside the (resolved) target and moved over it by
/// commit(). Output is buffered and checked on every flush: after a write error (disk full,
/// file size limit) the temporary keeps only its complete lines, and every later write throws
/// the same error. The destructor removes a temporary that was neither moved nor kept.
class AtomicFile {
 public:
  explicit AtomicFile(const std::filesystem::path& target)
      : target_(target), resolved_(check_output_path(target)) {
    buffer_.reserve(kBufferBytes);  // before the file exists: nothing to clean up if it throws
    struct stat existing {};
    const bool replaces = ::stat(resolved_.c_str(), &existing) == 0;
    // O_EXCL: never write through something that appeared under the temporary's name; a
    // leftover of a killed process with the same pid gets a numbered sibling instead.
    for (int attempt = 0; fd_ < 0; ++attempt) {
      temporary_ = resolved_;
      temporary_ += ".tmp." + std::to_string(::getpid()) + (attempt ? "." + std::to_string(attempt) : "");
      fd_ = ::open(temporary_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      if (fd_ < 0 && (errno != EEXIST || attempt == 99))
        throw std::runtime_error("cannot create '" + temporary_.string() + "': " + std::strerror(errno));
    }
    // A replaced file keeps its permissions.
    if (replaces) (void)::fchmod(fd_, existing.st_mode & 07777);
  }
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!temporary_kept_) ::unlink(temporary_.c_str());
  }

  const std::filesystem::path& target() const { return target_; }
  /// The regular file that commit() replaces (the target with its links followed).
  const std::filesystem::path& resolved_target() const { return resolved_; }
  const std::filesystem::path& temporary() const { return temporary_; }
  /// Moved or kept: nothing more can be written.
  bool finished() const { return finished_; }

  void append(std::string_view text) {
    if (!error_.empty()) throw std::runtime_error(error_);
    if (buffer_.size() + text.size() > kBufferBytes) flush();
    buffer_.append(text);
  }
  /// Room for `bytes` more in the buffer (flushing first if needed), for formatting in place.
  char* reserve(std::size_t bytes) {
    if (!error_.empty()) throw std::runtime_error(error_);
    if (buffer_.size() + bytes > kBufferBytes) flush();
    const std::size_t used = buffer_.size();
    buffer_.resize(used + bytes);
    return buffer_.data() + used;
  }
  /// Gives back the unused end of the last reserve().
  void unreserve(char* end) { buffer_.resize(static_cast<std::size_t>(end - buffer_.data())); }

  /// Writes out the buffer; throws std::runtime_error on a write error.
  void flush() {
    if (!error_.empty()) throw std::runtime_error(error_);
    std::size_t done = 0;
    while (done < buffer_.size()) {
      const ssize_t n = ::write(fd_, buffer_.data() + done, buffer_.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int error = n < 0 ? errno : EIO;
        // Keep the complete lines that reached the file, drop a torn last one.
        const void* newline = done ? ::memrchr(buffer_.data(), '\n', done) : nullptr;
        const off_t kept =
            size_ + (newline ? static_cast<const char*>(newline) - buffer_.data() + 1 : 0);
        truncate_to(kept);
        buffer_.clear();
        fail("writing '" + target_.string() + "' failed: " + std::strerror(error));
      }
      done += static_cast<std::size_t>(n);
    }
    size_ += static_cast<off_t>(buffer_.size());
    buffer_.clear();
  }

  /// Replaces the target with what was written. Throws std::runtime_error when the data could
  /// not be written out (the file stays open: keep_as() can still keep it) or when the move
  /// failed, in which case the temporary is kept and the message names it.
  void commit() { finish(resolved_); }

  /// Moves what was written to `destination` (links followed, non-regular files refused) with
  /// `last_line` appended. Works after a write error too: lines are dropped from the end (never
  /// the first) until last_line fits; returns false when even that failed (the lines are kept
  /// without it). Throws like commit() when the move fails.
  bool keep_as(const std::filesystem::path& destination, const std::string& last_line) {
    bool written = false;
    if (fd_ >= 0) {
      error_.clear();  // one more try: the buffer's torn end is already gone
      try {
        flush();
      } catch (const std::runtime_error&) {
      }
      written = append_dropping_lines(last_line + "\n");
    }
    std::filesystem::path resolved;
    try {
      resolved = resolve_output_path(destination);
    } catch (const std::runtime_error& e) {
      // Something that is not a regular file took the destination's place: leave it alone
      // and keep the data where they are.
      if (fd_ >= 0) ::close(fd_);
      fd_ = -1;
      finished_ = temporary_kept_ = true;
      throw std::runtime_error(std::string(e.what()) + "; the data are kept in '" + temporary_.string() + "'");
    }
    finish(resolved, /*after_failure=*/true);
    return written;
  }

 private:
  // As stdio's BUFSIZ: a write error shows within a few rows of where it happened.
  static constexpr std::size_t kBufferBytes = 8192;

  [[noreturn]] void fail(const std::string& message) {
    error_ = message;
    throw std::runtime_error(message);
  }
  void truncate_to(off_t size) {
    if (::ftruncate(fd_, size) == 0) size_ = size;
  }
  bool write_at_end(std::string_view text) {
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::pwrite(fd_, text.data() + done, text.size() - done, size_ + static_cast<off_t>(done));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        truncate_to(size_);
        return false;
      }
      done += static_cast<std::size_t>(n);
    }
    size_ += static_cast<off_t>(text.size());
    return true;
  }
  // Writes `text` at the end, dropping trailing lines (not the first) to make room.
  bool append_dropping_lines(std::string_view text) {
    for (int attempt = 0; attempt < 64; ++attempt) {
      if (write_at_end(text)) return true;
      if (size_ <= 1) return false;
      // The end of the line before the last one.
      char tail[8192];
      const off_t from = std::max<off_t>(0, size_ - 1 - static_cast<off_t>(sizeof tail));
      const ssize_t n = ::pread(fd_, tail, static_cast<std::size_t>(size_ - 1 - from), from);
      if (n <= 0) return false;
      const void* newline = ::memrchr(tail, '\n', static_cast<std::size_t>(n));
      if (newline == nullptr) return false;  // one line left (never dropped) or a huge one
      const off_t end = from + (static_cast<const char*>(newline) - tail) + 1;
      truncate_to(end);
      if (size_ != end) return false;
    }
    return false;
  }

  void finish(const std::filesystem::path& destination, bool after_failure = false) {
    if (finished_) throw std::logic_error("AtomicFile: already finished");
    if (fd_ >= 0) {
      if (!after_failure) flush();  // throws, leaving the file open for keep_as()
      // On disk before it replaces anything: a crash must not leave an empty target.
      if (::fsync(fd_) != 0 && !after_failure)
        fail("writing '" + target_.string() + "' failed: " + std::strerror(errno));
      const int closed = ::close(fd_);
      const int close_error = errno;
      fd_ = -1;
      if (closed != 0 && !after_failure) {
        fail("writing '" + target_.string() + "' failed: " + std::strerror(close_error));
      }
    }
    finished_ = true;
    // rename() would silently replace a FIFO or device that appeared since the start.
    struct stat st {};
    if (::lstat(destination.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
      temporary_kept_ = true;
      throw std::runtime_error("'" + destination.string() + "' is no longer a regular file; it was left alone "
                               "and the data are kept in '" + temporary_.string() + "'");
    }
    if (::rename(temporary_.c_str(), destination.c_str()) != 0) {
      const int error = errno;  // read before anything else can overwrite it
      temporary_kept_ = true;
      throw std::runtime_error("cannot move '" + temporary_.string() + "' to '" + destination.string() +
                               "': " + std::strerror(error) + "; the data are kept in '" +
                               temporary_.string() + "'");
    }
    temporary_kept_ = true;  // it is the destination now
  }

  std::filesystem::path target_;
  std::filesystem::path resolved_;
  std::filesystem::path temporary_;
  int fd_ = -1;
  off_t size_ = 0;  // bytes in the file
  std::string buffer_;
  std::string error_;
  bool finished_ = false;
  bool temporary_kept_ = false;
};

/// Writes `text` to `path` atomically (see AtomicFile); throws std::runtime_error naming the
/// file on any failure, the target untouched.
inline void write_file_atomically(const std::filesystem::path& path, std::string_view text) {
  AtomicFile file(path);
  file.append(text);
  file.commit();
}

/// CSV trace written atomically. Construction fails (std::runtime_error naming the path) when
/// the folder does not exist or is not writable, or when the target or its partial file is not
/// a regular file; nothing is created then. row() throws StopRequested once request_stop() was
/// called, and std::runtime_error at the first write error.
class CsvTraceFile final : public TraceSink {
 public:
  explicit CsvTraceFile(const std::filesystem::path& target) : file_(target) {
    // Refused before any work rather than after a failed run.
    partial_ = resolve_output_path(partial_path(file_.resolved_target()));
  }

  void header(const std::vector<std::string>& columns) override {
    columns_ = columns.size();
    std::string line;
    for (std::size_t i = 0; i < columns.size(); ++i) line += (i ? "," : "") + columns[i];
    file_.append(line + "\n");
  }
  void row(const std::vector<double>& values) override {
    poll();
    if (values.size() != columns_) throw std::logic_error("CsvTraceFile: row width differs from header");
    // The same text as printf("%.12g") without printf's format parsing and locale: formatting
    // is a large share of a simulation's time (docs/performance.md).
    char* const begin = file_.reserve(32 * values.size() + 1);
    char* end = begin;
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (i) *end++ = ',';
      end = std::to_chars(end, end + 31, values[i], std::chars_format::general, 12).ptr;
    }
    *end++ = '\n';
    file_.unreserve(end);
    ++rows_;
  }

  void poll() override {
    if (const int signal_number = stop_signal()) throw StopRequested(signal_number);
  }

  /// Replaces the target with the complete trace; throws std::runtime_error like
  /// AtomicFile::commit() (after a write error, keep_as_partial() can still keep the rows).
  void commit() { file_.commit(); }
  /// Keeps what was written as `<stem>.partial.csv` beside the resolved target, ending with
  /// `# PARTIAL: <reason>` (where the disk allows); returns that path. The target itself is
  /// left untouched. Throws std::runtime_error naming the kept temporary when the move fails.
  std::filesystem::path keep_as_partial(const std::string& reason) {
    std::string line = reason;
    for (char& ch : line)
      if (ch == '\n' || ch == '\r') ch = ' ';
    marked_ = file_.keep_as(partial_, "# PARTIAL: " + line);
    return partial_;
  }
  /// Whether the partial file ends with its "# PARTIAL:" line (false only when the disk had no
  /// room even for it).
  bool partial_marked() const { return marked_; }
  bool finished() const { return file_.finished(); }
  const std::filesystem::path& temporary() const { return file_.temporary(); }
  /// Rows handed to row() (a write error may have cost the last ones).
  long rows() const { return rows_; }

  static std::filesystem::path partial_path(const std::filesystem::path& target) {
    std::filesystem::path partial = target;
    partial.replace_filename(target.stem().string() + ".partial" + target.extension().string());
    return partial;
  }

 private:
  AtomicFile file_;
  std::filesystem::path partial_;
  std::size_t columns_ = 0;
  long rows_ = 0;
  bool marked_ = false;
};

}  // namespace backstep::sim
