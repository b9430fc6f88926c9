// The ehss_sim binary as a user meets it: help, version, the CSV it writes, refusals of bad
// input (exit 2, one line on stderr naming the flag, nothing written), failures (exit 3,
// partial file kept, an earlier good trace untouched), byte-identical reruns; paths that are
// not regular files, the row limit, write errors (a file size limit), signals, a failed move.
// Every exit is 0, 2, 3 or 128 + the signal sent: never an abort.
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/ehss/model.hpp"

namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs ehss_sim with `arguments` in `folder`.
// A leading "--as-nobody " runs it as user nobody (setpriv), for permission tests as root.
Result run(std::string arguments, const fs::path& folder) {
  const fs::path err_file = folder / ".stderr";
  std::string program = EHSS_SIM_PATH;
  std::string prefix;
  if (arguments.rfind("--as-nobody ", 0) == 0) {
    arguments.erase(0, 12);
    prefix = "setpriv --reuid=65534 --regid=65534 --clear-groups ";
    // nobody may not reach the build tree (e.g. a checkout under /root): run a copy from the
    // test's own folder in the temporary directory.
    const fs::path copy = folder / "ehss_sim_for_nobody";
    fs::copy_file(program, copy, fs::copy_options::overwrite_existing);
    fs::permissions(copy, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                              fs::perms::others_read | fs::perms::others_exec);
    program = copy.string();
  }
  const std::string command = "cd '" + folder.string() + "' && " + prefix + "'" + program + "' " +
                              arguments + " 2>'" + err_file.string() + "'";
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buffer{};
  std::size_t count = 0;
  while ((count = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) r.out.append(buffer.data(), count);
  const int status = pclose(pipe);
  // As a shell reports it: 128 + n for a death by signal n (134 would be an abort).
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
  std::ifstream err(err_file);
  std::stringstream text;
  text << err.rdbuf();
  r.err = text.str();
  fs::remove(err_file);
  return r;
}

void write_file(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// ehss_sim started directly (fork + exec, no shell), for what popen cannot do: a file size
// limit, signals to the process itself. stdout and stderr go to files in `folder`.
struct Spawned {
  pid_t pid = -1;
  fs::path err_file;  // stderr, once wait_for() returned
  std::shared_ptr<std::thread> reader;
};

Spawned spawn(const std::vector<std::string>& arguments, const fs::path& folder, rlim_t file_size_limit = 0,
              int ignored_signal = 0) {
  Spawned s;
  s.err_file = folder / ".stderr";
  std::vector<std::string> args{EHSS_SIM_PATH};
  args.insert(args.end(), arguments.begin(), arguments.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string out_path = (folder / ".stdout").string();
  // stderr through a pipe: a file would itself be cut short by the file size limit.
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0) return s;
  s.pid = ::fork();
  if (s.pid == 0) {
    // Only async-signal-safe calls between fork and exec (the test process has threads).
    if (::chdir(folder.c_str()) != 0) ::_exit(120);
    const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out < 0 || ::dup2(out, 1) < 0 || ::dup2(pipe_fds[1], 2) < 0) ::_exit(121);
    // Whatever the test runner left: the defaults a user's shell gives, all signals unblocked.
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGXFSZ}) ::signal(sig, SIG_DFL);
    if (ignored_signal) ::signal(ignored_signal, SIG_IGN);  // as nohup does for SIGHUP
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    if (file_size_limit) {
      const struct rlimit limit{file_size_limit, file_size_limit};
      if (::setrlimit(RLIMIT_FSIZE, &limit) != 0) ::_exit(122);
    }
    ::execv(argv[0], argv.data());
    ::_exit(123);
  }
  ::close(pipe_fds[1]);
  const int read_end = pipe_fds[0];
  const fs::path err_file = s.err_file;
  s.reader = std::make_shared<std::thread>([read_end, err_file] {
    std::string text;
    char buffer[4096];
    ssize_t n = 0;
    while ((n = ::read(read_end, buffer, sizeof buffer)) > 0 || (n < 0 && errno == EINTR))
      if (n > 0) text.append(buffer, static_cast<std::size_t>(n));
    ::close(read_end);
    std::ofstream(err_file, std::ios::binary) << text;
  });
  return s;
}

// The exit status as a shell reports it (128 + n for a death by signal n).
int wait_for(const Spawned& s) {
  int status = 0;
  while (::waitpid(s.pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (s.reader && s.reader->joinable()) s.reader->join();
  return WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream stream(text);
  std::string line;
  while (std::getline(stream, line)) lines.push_back(line);
  return lines;
}

// The comma-separated fields of one CSV line.
std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(field);
  return fields;
}

std::string joined(const std::vector<std::string>& parts, char separator) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? std::string(1, separator) : std::string()) + parts[i];
  return out;
}

// The files in `folder` whose names contain ".tmp.": temporaries left behind.
std::vector<std::string> temporaries_in(const fs::path& folder) {
  std::vector<std::string> found;
  for (const auto& entry : fs::directory_iterator(folder))
    if (entry.path().filename().string().find(".tmp.") != std::string::npos)
      found.push_back(entry.path().filename().string());
  return found;
}

// Waits (polling; a guard, not a timing assertion) until `folder` holds a temporary of at
// least `bytes`: the run is under way and has rows on disk. Returns its path.
fs::path wait_for_temporary(const fs::path& folder, std::uintmax_t bytes) {
  for (int i = 0; i < 6000; ++i) {
    for (const auto& entry : fs::directory_iterator(folder)) {
      std::error_code ec;
      if (entry.path().filename().string().find(".tmp.") != std::string::npos &&
          fs::file_size(entry.path(), ec) >= bytes && !ec)
        return entry.path();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return {};
}

// Every line but the last has `columns` comma-separated fields; the last is "# PARTIAL: ...".
void expect_partial_trace(const std::string& text, std::size_t columns, const std::string& reason) {
  const std::vector<std::string> lines = lines_of(text);
  ASSERT_GE(lines.size(), 2u);
  EXPECT_EQ(lines.front().rfind("t,", 0), 0u);
  EXPECT_EQ(lines.back().rfind("# PARTIAL: " + reason, 0), 0u) << lines.back();
  EXPECT_EQ(text.back(), '\n');
  for (std::size_t i = 0; i + 1 < lines.size(); ++i)
    ASSERT_EQ(static_cast<std::size_t>(std::count(lines[i].begin(), lines[i].end(), ',')) + 1, columns)
        << "line " << i + 1 << ": " << lines[i];
}

constexpr std::size_t kTraceColumns = 27;

class EhssSimCli : public ::testing::Test {
 protected:
  void SetUp() override {
    // Unique per process and test: ctest -j runs tests (and other builds' copies) in parallel.
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "_" + info->name();
    std::replace(name.begin(), name.end(), '/', '_');
    folder_ = fs::temp_directory_path() / ("ehss_sim_cli_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    // Readable and searchable by other users whatever the umask (the nobody test needs it).
    fs::permissions(folder_, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                                 fs::perms::others_read | fs::perms::others_exec);
  }
  void TearDown() override { fs::remove_all(folder_); }
  std::size_t files_in_folder() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(folder_), fs::directory_iterator()));
  }
  fs::path folder_;
};

TEST_F(EhssSimCli, HelpListsTheOptionsAndExitsZero) {
  const Result r = run("--help", folder_);
  EXPECT_EQ(r.exit_code, 0);
  for (const char* flag : {"--case", "--duration", "--gains", "--gamma", "--plant", "--rtol", "--atol",
                           "--output-step", "--out", "--version", "--controller", "--scenario", "--print-scenario"})
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
}

TEST_F(EhssSimCli, VersionExitsZero) {
  const Result r = run("--version", folder_);
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("ehss_sim"), std::string::npos);
}

TEST_F(EhssSimCli, WritesTheDocumentedCsvHeaderAndRows) {
  const Result r = run("--case step --duration 0.01 --out trace.csv", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(folder_ / "trace.csv");
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header,
            "t,y_r,x_L,v_L,P_L,x_v,v_v,u,e,z1,z2,z3,z4,z5,V,Q,theta1_hat,theta2_hat,theta3_hat,"
            "theta4_hat,theta5_hat,theta6_hat,b2_hat,b3_hat,rho2_hat,rho3_hat,rho5_hat");
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 11);  // t = 0, 0.001, ..., 0.01
  EXPECT_EQ(files_in_folder(), 1u);  // no temporary left behind
}

struct Refusal {
  const char* arguments;
  const char* flag_named;  // what the one-line message must name
};

// gtest prints the arguments in a failure's parameter line.
void PrintTo(const Refusal& refusal, std::ostream* os) { *os << refusal.arguments; }

// The test's name from its arguments, without the common "--out a.csv":
// "--out a.csv --atol -1e-9" -> "atol_minus1e_9", "--gains 1,2,x,4,5" -> "gains_1_2_x_4_5".
std::string refusal_name(const ::testing::TestParamInfo<Refusal>& info) {
  std::stringstream words(info.param.arguments);
  std::vector<std::string> tokens;
  for (std::string token; words >> token;) tokens.push_back(token);
  std::string name;
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    if (tokens[i] == "--out" && i + 1 < tokens.size() && tokens[i + 1] == "a.csv") {
      ++i;
      continue;
    }
    std::string token = tokens[i].rfind("--", 0) == 0 ? tokens[i].substr(2) : tokens[i];
    std::string word;
    for (std::size_t k = 0; k < token.size(); ++k) {
      const char ch = token[k];
      const bool digit_follows = k + 1 < token.size() && std::isdigit(static_cast<unsigned char>(token[k + 1]));
      if (std::isalnum(static_cast<unsigned char>(ch)))
        word += ch;
      else if (ch == '-' && k == 0 && digit_follows)
        word += "minus";
      else if (ch == '.' && k > 0 && std::isdigit(static_cast<unsigned char>(token[k - 1])) && digit_follows)
        word += 'p';
      else if (!word.empty() && word.back() != '_')
        word += '_';
    }
    if (!name.empty()) name += '_';
    name += word;
  }
  return name;
}

class EhssSimCliRefusal : public EhssSimCli, public ::testing::WithParamInterface<Refusal> {};

TEST_P(EhssSimCliRefusal, ExitsTwoWithOneLineNamingTheFlagAndWritesNothing) {
  const Refusal refusal = GetParam();
  const Result r = run(std::string(refusal.arguments) + " --duration 0.01", folder_);
  EXPECT_EQ(r.exit_code, 2) << refusal.arguments << "\n" << r.err;
  EXPECT_NE(r.err.find(refusal.flag_named), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(files_in_folder(), 0u);
}

INSTANTIATE_TEST_SUITE_P(
    BadInput, EhssSimCliRefusal,
    ::testing::Values(Refusal{"--no-such-flag --out a.csv", "--no-such-flag"},
                      Refusal{"--out a.csv --rtol", "--rtol"},
                      Refusal{"--out a.csv --atol abc", "--atol"},
                      Refusal{"--out a.csv --rtol nan", "--rtol"},
                      Refusal{"--out a.csv --output-step inf", "--output-step"},
                      Refusal{"--out a.csv --atol -1e-9", "--atol"},
                      Refusal{"--out a.csv --output-step 0", "--output-step"},
                      Refusal{"--out a.csv --output-step 0.5", "--output-step"},
                      Refusal{"--out a.csv --gains 1,2,3,4", "--gains"},
                      Refusal{"--out a.csv --gains 1,2,3,4,5,6", "--gains"},
                      Refusal{"--out a.csv --gains 1,2,0,4,5", "--gains"},
                      Refusal{"--out a.csv --gains 1,2,x,4,5", "--gains"},
                      Refusal{"--out a.csv --gains 1,2,nan,4,5", "--gains"},
                      Refusal{"--out a.csv --gamma -1", "--gamma"},
                      Refusal{"--out a.csv --case ramp", "--case"},
                      Refusal{"--out a.csv --plant toy", "--plant"},
                      Refusal{"--out no/such/folder/a.csv", "--out"},
                      Refusal{"--out a.csv --sample-rate -5", "--sample-rate"},
                      Refusal{"--out a.csv --sample-rate abc", "--sample-rate"},
                      Refusal{"--out a.csv --sample-rate inf", "--sample-rate"},
                      Refusal{"--out a.csv --sample-rate 10", "--sample-rate"},  // period > duration
                      Refusal{"--out a.csv --noise loud --sample-rate 5000", "--noise"},
                      Refusal{"--out a.csv --noise on", "--noise"},  // needs a sample rate
                      Refusal{"--out a.csv --noise-scale -1 --sample-rate 5000", "--noise-scale"},
                      Refusal{"--out a.csv --seed x --sample-rate 5000", "--seed"},
                      Refusal{"--out a.csv --seed -3 --sample-rate 5000", "--seed"},
                      Refusal{"--out a.csv --delay-samples -1 --sample-rate 5000", "--delay-samples"},
                      Refusal{"--out a.csv --delay-samples 1.5 --sample-rate 5000", "--delay-samples"},
                      Refusal{"--out a.csv --delay-samples 2", "--delay-samples"},  // needs a rate
                      Refusal{"--out a.csv --sine-frequency 10", "--sine-frequency"},  // a step
                      Refusal{"--out a.csv --case sine --sine-amplitude 0", "--sine-amplitude"},
                      Refusal{"--out a.csv --spool-limit -1e-3", "--spool-limit"},
                      Refusal{"--out a.csv --spool-limit nan", "--spool-limit"},
                      Refusal{"--out a.csv --modes m.csv --sample-rate 5000", "--modes"},
                      Refusal{"--out a.csv --modes --case", "--modes: is missing its value"},
                      // Item 8: own messages, under- and overflow refused, the flag named.
                      Refusal{"--out a.csv --max-steps 0", "--max-steps: must be a positive integer, got 0"},
                      Refusal{"--out a.csv --max-steps 1.5", "--max-steps: must be a positive integer"},
                      Refusal{"--out a.csv --rtol 0", "--rtol: must be positive and finite, got 0"},
                      Refusal{"--out a.csv --gamma 1e-400", "--gamma: is out of range"},
                      Refusal{"--out a.csv --atol 1e-320", "--atol: is out of range"},
                      Refusal{"--out a.csv --rtol 1e400", "--rtol: is out of range"},
                      Refusal{"--out a.csv --gamma 1e300", "--gamma: must be 0 or from"},
                      Refusal{"--out a.csv --gamma 1e-300", "--gamma: must be 0 or from"},
                      Refusal{"--out a.csv --gains 1,2,3,4,1e-400", "--gains"},
                      // Item 7: a string option followed by the next flag is missing its value.
                      Refusal{"--out --case", "--out: is missing its value (next came --case)"},
                      Refusal{"--case --out a.csv", "--case: is missing its value"},
                      Refusal{"--gains --out a.csv", "--gains: is missing its value"},
                      Refusal{"--plant --out a.csv", "--plant: is missing its value"},
                      Refusal{"--controller --out a.csv", "--controller: is missing its value"},
                      Refusal{"--out a.csv --max-rows --rtol", "--max-rows: is missing its value"},
                      // Item 3: the row limit, checked before anything is written.
                      Refusal{"--out a.csv --output-step 1e-12", "--max-rows"},
                      Refusal{"--out a.csv --max-rows 10", "--max-rows"},
                      Refusal{"--out a.csv --max-rows 0", "--max-rows: must be an integer from 1 to"}),
    refusal_name);

// Whole argument lists (no --duration appended).
class EhssSimCliRefusalAsIs : public EhssSimCli, public ::testing::WithParamInterface<Refusal> {};

TEST_P(EhssSimCliRefusalAsIs, ExitsTwoWithOneLineNamingTheFlagAndWritesNothing) {
  const Refusal refusal = GetParam();
  const Result r = run(refusal.arguments, folder_);
  EXPECT_EQ(r.exit_code, 2) << refusal.arguments << "\n" << r.err;
  EXPECT_NE(r.err.find(refusal.flag_named), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.err.find("179769"), std::string::npos) << r.err;  // no 309-digit DBL_MAX
  EXPECT_EQ(files_in_folder(), 0u);
}

INSTANTIATE_TEST_SUITE_P(
    BadInput, EhssSimCliRefusalAsIs,
    ::testing::Values(
        // Item 2: grids whose interval count overflowed a long used to run 0 intervals, exit 0.
        Refusal{"--duration 1e20 --out a.csv", "--max-rows"},
        Refusal{"--duration 1e20 --max-rows 1000000000000000 --out a.csv", "--max-rows"},
        Refusal{"--duration 1e300 --output-step 1e-300 --out a.csv", "--max-rows"},
        Refusal{"--output-step 5e-324 --out a.csv", "--output-step: is out of range"},
        Refusal{"--duration 1e400 --out a.csv", "--duration: is out of range"},
        // Item 4: the study's limits, refused before the folder is even created.
        Refusal{"study --out s --jobs 100000", "--jobs: must be an integer from 1 to 256, got 100000"},
        Refusal{"study --out s --jobs 0", "--jobs: must be an integer from 1 to 256, got 0"},
        Refusal{"study --out s --draws 2147483647", "--draws: must be an integer from 0 to 10000"},
        Refusal{"study --out s --draws 99999999999999999999", "--draws: must be an integer from 0 to 10000"},
        Refusal{"study --out s --draws -1", "--draws"},
        Refusal{"study --out s --seed -1", "--seed"},
        Refusal{"study --out --jobs 2", "--out: is missing its value (next came --jobs)"}),
    refusal_name);

TEST_F(EhssSimCli, TheRowLimitCountsEveryRowAndCanBeRaised) {
  // 0.02 s at 1 ms: t = 0, 0.001, ..., 0.02 is 21 rows.
  const Result refused = run("--duration 0.02 --max-rows 20 --out a.csv", folder_);
  EXPECT_EQ(refused.exit_code, 2) << refused.err;
  EXPECT_NE(refused.err.find("21 rows"), std::string::npos) << refused.err;
  EXPECT_EQ(files_in_folder(), 0u);
  const Result r = run("--duration 0.02 --max-rows 21 --out a.csv", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(lines_of(read_file(folder_ / "a.csv")).size(), 22u);  // header + 21 rows
}

// ---- Item 1: only regular files are replaced ------------------------------------------------

struct NonRegular {
  const char* name;
  const char* out;  // the --out value, relative to the test's folder
};

void PrintTo(const NonRegular& p, std::ostream* os) { *os << p.name; }

class EhssSimCliNonRegular : public EhssSimCli, public ::testing::WithParamInterface<NonRegular> {
 protected:
  // Creates what --out names; returns its file type, which must not change.
  fs::file_type make(const std::string& kind) {
    if (kind == "fifo") {
      EXPECT_EQ(::mkfifo((folder_ / "out.csv").c_str(), 0644), 0);
    }
    if (kind == "socket") {
      socket_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
      sockaddr_un address{};
      address.sun_family = AF_UNIX;
      // Bound by a relative name: sun_path holds only 108 bytes, a long TMPDIR would not fit.
      std::strncpy(address.sun_path, "out.csv", sizeof address.sun_path - 1);
      const fs::path cwd = fs::current_path();
      fs::current_path(folder_);
      EXPECT_EQ(::bind(socket_, reinterpret_cast<sockaddr*>(&address), sizeof address), 0) << std::strerror(errno);
      fs::current_path(cwd);
    }
    if (kind == "folder") fs::create_directories(folder_ / "out.csv" / "inside");
    if (kind == "link_to_dev_null") fs::create_symlink("/dev/null", folder_ / "out.csv");
    if (kind == "link_to_fifo") {
      EXPECT_EQ(::mkfifo((folder_ / "fifo").c_str(), 0644), 0);
      fs::create_symlink("fifo", folder_ / "out.csv");
    }
    if (kind == "dev_null" || kind == "dev_stdout") return fs::status("/dev/null").type();
    return fs::status(folder_ / "out.csv").type();
  }
  void TearDown() override {
    if (socket_ >= 0) ::close(socket_);
    EhssSimCli::TearDown();
  }
  int socket_ = -1;
};

TEST_P(EhssSimCliNonRegular, IsRefusedWithExitTwoAndLeftAsItWas) {
  const NonRegular p = GetParam();
  const fs::file_type type = make(p.name);
  const std::size_t before = files_in_folder();
  const Result r = run(std::string("--duration 0.01 --out ") + p.out, folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
  EXPECT_TRUE(r.err.find("not a regular file") != std::string::npos ||
              r.err.find("is a folder") != std::string::npos ||
              r.err.find("stands for an open file") != std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(files_in_folder(), before);
  EXPECT_TRUE(temporaries_in(folder_).empty());
  if (std::string(p.out).rfind("/dev/", 0) == 0 || std::string(p.name) == "link_to_dev_null") {
    EXPECT_TRUE(fs::is_character_file("/dev/null"));
    EXPECT_TRUE(temporaries_in("/dev").empty());
  } else {
    EXPECT_EQ(fs::status(folder_ / "out.csv").type(), type);
  }
  if (std::string(p.name) == "link_to_dev_null") {
    EXPECT_TRUE(fs::is_symlink(folder_ / "out.csv"));
  }
}

INSTANTIATE_TEST_SUITE_P(
    OutPaths, EhssSimCliNonRegular,
    ::testing::Values(NonRegular{"fifo", "out.csv"}, NonRegular{"socket", "out.csv"},
                      NonRegular{"folder", "out.csv"}, NonRegular{"dev_null", "/dev/null"},
                      NonRegular{"dev_stdout", "/dev/stdout"}, NonRegular{"link_to_dev_null", "out.csv"},
                      NonRegular{"link_to_fifo", "out.csv"}),
    [](const ::testing::TestParamInfo<NonRegular>& info) { return std::string(info.param.name); });

TEST_F(EhssSimCli, ASymlinkIsFollowedItsTargetReplacedAndTheLinkKept) {
  fs::create_directories(folder_ / "sub");
  { std::ofstream(folder_ / "sub" / "real.csv") << "old\n"; }
  fs::create_symlink("sub/real.csv", folder_ / "link.csv");
  fs::create_symlink("link.csv", folder_ / "chain.csv");
  const Result r = run("--duration 0.01 --out chain.csv", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(folder_ / "chain.csv"));
  EXPECT_TRUE(fs::is_symlink(folder_ / "link.csv"));
  EXPECT_EQ(fs::read_symlink(folder_ / "link.csv"), fs::path("sub/real.csv"));
  const std::vector<std::string> lines = lines_of(read_file(folder_ / "sub" / "real.csv"));
  ASSERT_EQ(lines.size(), 12u);
  EXPECT_EQ(lines[0].rfind("t,y_r,", 0), 0u);
  EXPECT_TRUE(temporaries_in(folder_).empty());
  EXPECT_TRUE(temporaries_in(folder_ / "sub").empty());
  EXPECT_EQ(files_in_folder(), 3u);  // sub, link.csv, chain.csv

  // A dangling link: its target is created, as a shell's > would.
  fs::create_symlink("sub/new.csv", folder_ / "dangling.csv");
  ASSERT_EQ(run("--duration 0.01 --out dangling.csv", folder_).exit_code, 0);
  EXPECT_TRUE(fs::is_symlink(folder_ / "dangling.csv"));
  EXPECT_EQ(lines_of(read_file(folder_ / "sub" / "new.csv")).size(), 12u);
}

TEST_F(EhssSimCli, AFailedRunThroughASymlinkKeepsItsPartialBesideTheTarget) {
  fs::create_directories(folder_ / "sub");
  fs::create_symlink("sub/real.csv", folder_ / "link.csv");
  const Result r = run("--duration 0.5 --max-steps 30 --out link.csv", folder_);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("real.partial.csv"), std::string::npos) << r.err;
  expect_partial_trace(read_file(folder_ / "sub" / "real.partial.csv"), kTraceColumns, "");
  EXPECT_FALSE(fs::exists(folder_ / "sub" / "real.csv"));
  EXPECT_TRUE(fs::is_symlink(folder_ / "link.csv"));
  EXPECT_EQ(files_in_folder(), 2u);
}

// Item 1 and 4: the partial file's path is checked before the run, like --out itself (a
// folder there used to abort the process after the failed run).
TEST_F(EhssSimCli, APartialPathThatIsNotARegularFileIsRefusedUpFront) {
  fs::create_directories(folder_ / "trace.partial.csv" / "inside");
  Result r = run("--duration 0.5 --max-steps 30 --out trace.csv", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--out: 'trace.partial.csv' is a folder"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_directory(folder_ / "trace.partial.csv" / "inside"));
  fs::remove_all(folder_ / "trace.partial.csv");
  ASSERT_EQ(::mkfifo((folder_ / "trace.partial.csv").c_str(), 0644), 0);
  r = run("--duration 0.5 --max-steps 30 --out trace.csv", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("'trace.partial.csv' is not a regular file"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_fifo(folder_ / "trace.partial.csv"));
  EXPECT_EQ(files_in_folder(), 1u);
}

TEST_F(EhssSimCli, TheStudyRefusesANonRegularOutputFileBeforeAnyRun) {
  fs::create_directories(folder_ / "s");
  ASSERT_EQ(::mkfifo((folder_ / "s" / "summary.csv").c_str(), 0644), 0);
  const Result r = run("study --out s --jobs 1 --draws 0", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--out: 's/summary.csv' is not a regular file"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_fifo(folder_ / "s" / "summary.csv"));
  EXPECT_EQ(std::distance(fs::directory_iterator(folder_ / "s"), fs::directory_iterator()), 1);
}

TEST_F(EhssSimCli, TheStudyRefusesAnUnwritableFolderBeforeAnyRun) {
  fs::create_directories(folder_ / "locked");
  fs::permissions(folder_ / "locked", fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                                          fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  const std::string as_user = ::geteuid() == 0 ? "--as-nobody " : "";
  const Result r = run(as_user + "study --out locked --jobs 1 --draws 0", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--out: output folder 'locked' is not writable"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(folder_ / "locked"));
  fs::permissions(folder_ / "locked", fs::perms::owner_all);
}

// ---- Item 3: a write error stops the run at once --------------------------------------------

// A file size limit (ulimit -f) makes writes fail with EFBIG, unprivileged; SIGXFSZ is left at
// its default (a core dump), so the binary itself must ignore it.
TEST_F(EhssSimCli, AWriteErrorStopsTheRunAtOnceWithExitThreeAndKeepsTheRowsThatFit) {
  const Spawned s = spawn({"--case", "sine", "--duration", "10", "--out", "trace.csv"}, folder_, 100'000);
  EXPECT_EQ(wait_for(s), 3);
  const std::string err = read_file(s.err_file);
  EXPECT_NE(err.find("File too large"), std::string::npos) << err;
  // Stopped at the row that failed (~230 rows of ~430 bytes fit), not at t = 10 s.
  const std::size_t at = err.find("after t = ");
  ASSERT_NE(at, std::string::npos) << err;
  EXPECT_LT(std::stod(err.substr(at + 10)), 1.0) << err;
  const std::string partial = read_file(folder_ / "trace.partial.csv");
  EXPECT_LE(partial.size(), 100'000u);
  EXPECT_GT(lines_of(partial).size(), 100u);
  expect_partial_trace(partial, kTraceColumns, "writing ");
  EXPECT_NE(partial.find("File too large"), std::string::npos);
  EXPECT_FALSE(fs::exists(folder_ / "trace.csv"));
  EXPECT_TRUE(temporaries_in(folder_).empty());
}

// Item 4: a summary that cannot be written is an error (exit 3), not an abort.
TEST_F(EhssSimCli, TheStudyReportsFilesItCannotWriteWithExitThree) {
  const Spawned s = spawn({"study", "--out", "s", "--jobs", "1", "--draws", "0", "--skip-sampled"}, folder_, 1500);
  EXPECT_EQ(wait_for(s), 3);
  const std::string err = read_file(s.err_file);
  EXPECT_NE(err.find("writing 's/summary.csv' failed: File too large"), std::string::npos) << err;
  EXPECT_NE(err.find("files not written"), std::string::npos) << err;
  EXPECT_TRUE(temporaries_in(folder_ / "s").empty());
  // The traces that did not fit are kept as partial files, each with its header.
  const std::string partial = read_file(folder_ / "s" / "step_adaptive_cthesis_gamma1.partial.csv");
  expect_partial_trace(partial, kTraceColumns, "writing ");
}

TEST_F(EhssSimCli, SampledRunAddsTheMeasuredColumnsAndRerunsByteIdentically) {
  const std::string sampled = "--case sine --duration 0.05 --gamma 0 --sample-rate 5000 --noise on --seed 9 ";
  ASSERT_EQ(run(sampled + "--out a.csv", folder_).exit_code, 0);
  ASSERT_EQ(run(sampled + "--out b.csv", folder_).exit_code, 0);
  ASSERT_EQ(run("--case sine --duration 0.05 --gamma 0 --sample-rate 5000 --noise on --seed 10 --out c.csv", folder_).exit_code, 0);
  const std::string a = read_file(folder_ / "a.csv");
  EXPECT_EQ(a, read_file(folder_ / "b.csv"));
  EXPECT_NE(a, read_file(folder_ / "c.csv"));
  EXPECT_EQ(a.substr(0, a.find('\n')),
            "t,y_r,x_L,v_L,P_L,x_v,v_v,u,e,z1,z2,z3,z4,z5,V,Q,theta1_hat,theta2_hat,theta3_hat,"
            "theta4_hat,theta5_hat,theta6_hat,b2_hat,b3_hat,rho2_hat,rho3_hat,rho5_hat,"
            "u_computed,x_L_meas,P_L_meas,x_v_meas");  // the default sensors: x_L, P_L, x_v
}

TEST_F(EhssSimCli, SensorsFlagChoosesTheMeasuredColumnsAndRefusesBadListsNamingTheFlag) {
  const std::string sampled = "--case sine --duration 0.02 --gamma 0 --sample-rate 5000 ";
  ASSERT_EQ(run(sampled + "--sensors all --out all.csv", folder_).exit_code, 0);
  const std::string all = read_file(folder_ / "all.csv");
  EXPECT_NE(all.substr(0, all.find('\n')).find("u_computed,x_L_meas,v_L_meas,P_L_meas,x_v_meas,v_v_meas"),
            std::string::npos);
  for (const char* bad : {"x_L,speed", "x_L,x_L", "", "P_L,x_v"}) {
    const Result r = run(sampled + "--sensors '" + bad + "' --out bad.csv", folder_);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("--sensors"), std::string::npos) << bad << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(folder_ / "bad.csv")) << bad;
  }
  const Result modular = run(sampled + "--design modular --sensors x_L,x_v --out bad.csv", folder_);
  EXPECT_EQ(modular.exit_code, 2);
  EXPECT_NE(modular.err.find("--sensors"), std::string::npos) << modular.err;
  const Result oracle = run(sampled + "--estimates true --out bad.csv", folder_);
  EXPECT_EQ(oracle.exit_code, 2);
  EXPECT_NE(oracle.err.find("--estimates"), std::string::npos) << oracle.err;
}

TEST_F(EhssSimCli, IntegratorFlagChoosesWhatIntegratesBetweenSamplesAndRefusesOthersNamingTheFlag) {
  const std::string sampled = "--case sine --duration 0.02 --gamma 0 --sample-rate 5000 ";
  const Result arkode = run(sampled + "--out arkode.csv", folder_);
  ASSERT_EQ(arkode.exit_code, 0) << arkode.err;
  EXPECT_NE(arkode.err.find("ARKODE: "), std::string::npos) << arkode.err;  // the default
  const Result cvode = run(sampled + "--integrator cvode --out cvode.csv", folder_);
  ASSERT_EQ(cvode.exit_code, 0) << cvode.err;
  EXPECT_NE(cvode.err.find("CVODE: "), std::string::npos) << cvode.err;
  EXPECT_NE(read_file(folder_ / "arkode.csv"), read_file(folder_ / "cvode.csv"));
  const Result continuous = run("--duration 0.02 --integrator arkode --out continuous.csv", folder_);
  ASSERT_EQ(continuous.exit_code, 0) << continuous.err;
  EXPECT_NE(continuous.err.find("CVODE: "), std::string::npos) << continuous.err;  // continuous: CVODE
  for (const char* bad : {"rk4", "", "ARKODE"}) {
    const Result r = run(sampled + "--integrator '" + bad + "' --out bad.csv", folder_);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("--integrator"), std::string::npos) << bad << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(folder_ / "bad.csv")) << bad;
  }
}

// The run's report names the design and whether its law ran on generated code.
TEST_F(EhssSimCli, TheReportSaysWhichLawRan) {
  const struct {
    const char* arguments;
    const char* report;
  } cases[] = {
      {"--duration 0.02", "thesis design (closed form)"},
      {"--duration 0.02 --design robust", "robust design (closed form)"},
      {"--duration 0.02 --design modular --sample-rate 5000", "modular design (closed form)"},
      {"--duration 0.02 --design modular --sample-rate 5000 --controller dual", "modular design (dual-number core)"},
  };
  for (const auto& c : cases) {
    const Result r = run(std::string(c.arguments) + " --out report.csv", folder_);
    ASSERT_EQ(r.exit_code, 0) << c.arguments << ": " << r.err;
    EXPECT_NE(r.err.find(c.report), std::string::npos) << c.arguments << ": " << r.err;
  }
}

// The per-unit estimate `name` and its σ as `identify` writes them ("#   b2     = v ± sd"); NaN
// when missing.
std::pair<double, double> identified(const std::string& out, const char* name) {
  std::pair<double, double> value_sd{std::nan(""), std::nan("")};
  const std::size_t at = out.find(std::string("#   ") + name + " ");
  if (at != std::string::npos)
    std::sscanf(out.c_str() + out.find('=', at) + 1, "%lf ± %lf", &value_sd.first, &value_sd.second);
  return value_sd;
}

// `identify` on the log (the trace) of the run `arguments` writes; the run's result if it failed.
Result identify_logged_run(const std::string& arguments, const fs::path& folder) {
  const Result logged = run(arguments + " --out log.csv", folder);
  if (logged.exit_code != 0) return logged;
  return run("identify --log log.csv", folder);
}

// The simulated rig's own b2, b3, b5: thesis Table 4.2 in the "*" model's per-unit coordinates.
Eigen::Vector3d rig_b() {
  const backstep::ehss::ControllerModel model(backstep::ehss::PhysicalParameters::thesis_table_4_2().nominal(),
                                              backstep::ehss::Scaling{});
  return model.parameters_of(backstep::ehss::PhysicalParameters::thesis_table_4_2()).b;
}

// Commissioning from a log: a simulated rig's own measurements (the trace's *_meas columns at
// the sample rate) identify its b3 and b5 within 3σ of the values the model defines for it. b2 is
// biased by the loop that recorded the log: the thesis sine hardly excites the load's inertia, and
// what informs b2 is the loop's answer to the pressure sensor's noise (docs/identification.md):
// within 20 % here (13 %, 2.5σ). b3's σ is 11 % (the prior's 30 %): the identifier's filters
// are fast (λ = 800 rad/s), and b3's regression is the noisiest (docs/identification.md).
TEST_F(EhssSimCli, IdentifyRecoversTheRigFromItsLoggedMeasurements) {
  const Result r = identify_logged_run(
      "--case sine --design modular --sample-rate 5000 --noise on --seed 3 --output-step 0.0002", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Eigen::Vector3d truth = rig_b();
  const std::pair<const char*, double> expected[] = {{"b3", truth(1)}, {"b5", truth(2)}};
  for (const auto& [name, value] : expected) {
    const auto [estimate, sd] = identified(r.out, name);
    EXPECT_LE(std::abs(estimate - value), 3.0 * sd) << name << " = " << estimate << " ± " << sd << " vs " << value;
    EXPECT_LT(sd, 0.15 * value) << name << ": the log identified it (the prior's σ is 30 %)";
  }
  const auto [b2, b2_sd] = identified(r.out, "b2");
  EXPECT_LE(std::abs(b2 / truth(0) - 1.0), 0.2) << b2 << " ± " << b2_sd;
  // The output is a scenario file: --scenario reads it.
  write_file(folder_ / "identified.toml", r.out);
  EXPECT_EQ(run("--scenario identified.toml --print-scenario", folder_).exit_code, 0);
}

// With --identifier-reading separate the trace holds the identifier's own reading (*_meas2),
// and identify reads those columns: the same estimates as a plain log of them. On this seed the
// log of the one, shared reading puts b2 six of its σ low (0.44 ± 0.075 against 0.889); the
// identifier's own reading holds it within 3σ.
TEST_F(EhssSimCli, IdentifyReadsTheIdentifiersOwnReadingWhereTheTraceHasIt) {
  ASSERT_EQ(run("--case sine --design modular --sample-rate 5000 --noise on --seed 47 --output-step 0.0002 "
                "--identifier-reading separate --out log.csv", folder_).exit_code, 0);
  const std::vector<std::string> lines = lines_of(read_file(folder_ / "log.csv"));
  ASSERT_GT(lines.size(), 1000u);
  // The same rows as a drive's log of the second reading: t, u, x_L, P_L, x_v.
  const std::vector<std::string> header = fields_of(lines[0]);
  auto index = [&](const std::string& name) {
    const auto found = std::find(header.begin(), header.end(), name);
    EXPECT_NE(found, header.end()) << name;
    return static_cast<std::size_t>(found - header.begin());
  };
  const std::size_t columns[] = {index("t"), index("u"), index("x_L_meas2"), index("P_L_meas2"), index("x_v_meas2")};
  std::string plain = "t,u,x_L,P_L,x_v\n";
  for (std::size_t k = 1; k < lines.size(); ++k) {
    if (lines[k].empty() || lines[k][0] == '#') continue;
    const std::vector<std::string> fields = fields_of(lines[k]);
    ASSERT_EQ(fields.size(), header.size()) << "line " << k + 1;
    for (std::size_t c = 0; c < 5; ++c) plain += fields[columns[c]] + (c < 4 ? "," : "\n");
  }
  write_file(folder_ / "plain.csv", plain);
  const Result from_trace = run("identify --log log.csv", folder_);
  const Result from_plain = run("identify --log plain.csv", folder_);
  ASSERT_EQ(from_trace.exit_code, 0) << from_trace.err;
  ASSERT_EQ(from_plain.exit_code, 0) << from_plain.err;
  const Eigen::Vector3d truth = rig_b();
  const char* names[] = {"b2", "b3", "b5"};
  for (int j = 0; j < 3; ++j) {
    const auto [estimate, sd] = identified(from_trace.out, names[j]);
    EXPECT_EQ(identified(from_plain.out, names[j]), std::make_pair(estimate, sd)) << names[j];
    EXPECT_LE(std::abs(estimate - truth(j)), 3.0 * sd) << names[j] << " = " << estimate << " ± " << sd;
  }
}

// A commissioning sine that accelerates the load (5 mm at 40 rad/s, 8 m/s²) identifies b2 from
// the log as well: b2 and b5 within 3σ with σ of 1–2 % and below 1 %; b3 keeps its prior's σ (a
// sine does not excite the flow gain apart from the pressure) and its truth lies within it.
TEST_F(EhssSimCli, IdentifyRecoversTheLoadsMassFromACommissioningSine) {
  const Result r = identify_logged_run("--case sine --sine-amplitude 0.005 --sine-frequency 40 --design modular "
                                       "--sample-rate 5000 --noise on --seed 3 --output-step 0.0002", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Eigen::Vector3d truth = rig_b();
  const struct {
    const char* name;
    double truth, largest_relative_sd;
  } expected[] = {{"b2", truth(0), 0.02}, {"b3", truth(1), 0.3}, {"b5", truth(2), 0.01}};
  for (const auto& e : expected) {
    const auto [estimate, sd] = identified(r.out, e.name);
    EXPECT_LE(std::abs(estimate - e.truth), 3.0 * sd) << e.name << " = " << estimate << " ± " << sd << " vs " << e.truth;
    EXPECT_LT(sd, e.largest_relative_sd * e.truth) << e.name;
  }
}

// The identifier's filters start from rest at a log's first row, with the command held before it
// unknown: the fit waits out their memory of that start, so the estimates do not depend on it.
// (Fitting from the first row, the valve's b5 read 359 with the logged first command and 663 with
// 0, the truth 650; on the 10 s log it moved by 12, a hundred of its σ.)
TEST_F(EhssSimCli, IdentifyDoesNotDependOnHowTheLogStarts) {
  ASSERT_EQ(run("--case sine --design modular --sample-rate 5000 --noise on --seed 1 --duration 2 "
                "--output-step 0.0002 --out log.csv", folder_).exit_code, 0);
  // The same log with the first row's command set to 0.
  std::vector<std::string> lines = lines_of(read_file(folder_ / "log.csv"));
  ASSERT_GE(lines.size(), 2u);
  const std::vector<std::string> header = fields_of(lines[0]);
  std::vector<std::string> first_row = fields_of(lines[1]);
  const std::size_t u = static_cast<std::size_t>(std::find(header.begin(), header.end(), "u") - header.begin());
  ASSERT_LT(u, first_row.size());
  ASSERT_GT(std::stod(first_row[u]), 1e-4) << "the first command is not small";
  first_row[u] = "0";
  lines[1] = joined(first_row, ',');
  write_file(folder_ / "started.csv", joined(lines, '\n') + "\n");
  const Result original = run("identify --log log.csv", folder_);
  const Result started = run("identify --log started.csv", folder_);
  ASSERT_EQ(original.exit_code, 0) << original.err;
  ASSERT_EQ(started.exit_code, 0) << started.err;
  for (const char* name : {"theta5", "theta6", "b2", "b3", "b5"}) {
    const auto [a, a_sd] = identified(original.out, name);
    const auto [b, b_sd] = identified(started.out, name);
    EXPECT_LE(std::abs(a - b), 0.1 * a_sd) << name << ": " << a << " ± " << a_sd << " against " << b << " ± " << b_sd;
  }
}

TEST_F(EhssSimCli, IdentifyRefusesABadLogNamingTheLine) {
  std::string good = "t,u,x_L,P_L,x_v\n";
  for (int k = 0; k < 200; ++k) good += std::to_string(k * 2e-4) + ",0.0001,0.0,1000.0,0.00001\n";
  write_file(folder_ / "good.csv", good);
  EXPECT_EQ(run("identify --log good.csv", folder_).exit_code, 0);
  struct Bad {
    const char* name;
    std::string text;
    const char* expected;
  };
  const Bad bad[] = {
      {"missing column", "t,u,x_L,x_v\n0,0,0,0\n", "no column 'P_L'"},
      {"time going back", "t,u,x_L,P_L,x_v\n0.1,0,0,0,0\n0.05,0,0,0,0\n", "good.csv:3"},
      {"NaN", "t,u,x_L,P_L,x_v\n0,0,0,0,0\n0.001,0,nan,0,0\n", ":3: column 'x_L'"},
      {"too short", "t,u,x_L,P_L,x_v\n0,0,0,0,0\n", "at least 100"},
  };
  for (const Bad& b : bad) {
    write_file(folder_ / "good.csv", b.text);
    const Result r = run("identify --log good.csv", folder_);
    EXPECT_EQ(r.exit_code, 2) << b.name << ": " << r.err;
    EXPECT_NE(r.err.find(b.expected), std::string::npos) << b.name << ": " << r.err;
    EXPECT_NE(r.err.find("--log"), std::string::npos) << b.name << ": " << r.err;
  }
  EXPECT_EQ(run("identify --log missing.csv", folder_).exit_code, 2);
}

TEST_F(EhssSimCli, ADivergingSampledRunExitsThreeWithTheReasonAndKeepsItsRows) {
  const Result r = run("--sample-rate 5000 --out trace.csv", folder_);  // the thesis design
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("diverged"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(folder_ / "trace.csv"));
  EXPECT_NE(read_file(folder_ / "trace.partial.csv").find("\n# PARTIAL: diverged"), std::string::npos);
}

// ---- Item 5: signals ------------------------------------------------------------------------

class EhssSimCliSignal : public EhssSimCli, public ::testing::WithParamInterface<int> {};

TEST_P(EhssSimCliSignal, StopsTheRunKeepsThePartialRowsAndLeavesNoTemporary) {
  const int signal_number = GetParam();
  const Spawned s = spawn({"--case", "sine", "--duration", "1000", "--out", "trace.csv"}, folder_);
  ASSERT_FALSE(wait_for_temporary(folder_, 20'000).empty()) << read_file(s.err_file);
  ASSERT_EQ(::kill(s.pid, signal_number), 0);
  EXPECT_EQ(wait_for(s), 128 + signal_number);  // died of the signal, after the cleanup
  const std::string err = read_file(s.err_file);
  EXPECT_NE(err.find("stopped after t = "), std::string::npos) << err;
  EXPECT_TRUE(temporaries_in(folder_).empty());
  EXPECT_FALSE(fs::exists(folder_ / "trace.csv"));
  const std::string partial = read_file(folder_ / "trace.partial.csv");
  EXPECT_GE(partial.size(), 20'000u);
  const char* name = signal_number == SIGINT ? "SIGINT" : signal_number == SIGTERM ? "SIGTERM" : "SIGHUP";
  expect_partial_trace(partial, kTraceColumns, std::string("interrupted by ") + name);
}

INSTANTIATE_TEST_SUITE_P(Signals, EhssSimCliSignal, ::testing::Values(SIGTERM, SIGINT, SIGHUP),
                         [](const ::testing::TestParamInfo<int>& info) {
                           return std::string(info.param == SIGINT ? "SIGINT" : info.param == SIGTERM ? "SIGTERM" : "SIGHUP");
                         });

TEST_F(EhssSimCli, ASignalIgnoredAtStartStaysIgnored) {
  // nohup ehss_sim ...: SIGHUP must not stop the run.
  const Spawned s = spawn({"--case", "sine", "--duration", "1000", "--out", "trace.csv"}, folder_, 0, SIGHUP);
  ASSERT_FALSE(wait_for_temporary(folder_, 20'000).empty()) << read_file(s.err_file);
  ASSERT_EQ(::kill(s.pid, SIGHUP), 0);
  ASSERT_FALSE(wait_for_temporary(folder_, 60'000).empty());  // still writing
  ASSERT_EQ(::kill(s.pid, SIGTERM), 0);
  EXPECT_EQ(wait_for(s), 128 + SIGTERM);
  expect_partial_trace(read_file(folder_ / "trace.partial.csv"), kTraceColumns, "interrupted by SIGTERM");
}

TEST_F(EhssSimCli, ASignalStopsTheStudyWithoutStartingMoreRunsOrLeavingTemporaries) {
  const Spawned s = spawn({"study", "--out", "s", "--jobs", "1", "--draws", "0"}, folder_);
  fs::create_directories(folder_ / "s");  // the study creates it; wait_for_temporary needs it now
  ASSERT_FALSE(wait_for_temporary(folder_ / "s", 8'000).empty()) << read_file(s.err_file);
  ASSERT_EQ(::kill(s.pid, SIGTERM), 0);
  EXPECT_EQ(wait_for(s), 128 + SIGTERM);
  EXPECT_TRUE(temporaries_in(folder_ / "s").empty());
  EXPECT_FALSE(fs::exists(folder_ / "s" / "summary.csv"));
  int interrupted = 0;
  for (const auto& entry : fs::directory_iterator(folder_ / "s")) {
    const std::string name = entry.path().filename().string();
    if (name.find(".partial.csv") == std::string::npos) continue;
    const std::string text = read_file(entry.path());
    interrupted += text.find("# PARTIAL: interrupted by SIGTERM") != std::string::npos;
  }
  EXPECT_EQ(interrupted, 1);  // the one run in progress; no later run started
}

// ---- Item 6: a failed move keeps the data and says why --------------------------------------

struct Obstacle {
  const char* name;
  const char* reason;  // in the message
};

void PrintTo(const Obstacle& p, std::ostream* os) { *os << p.name; }

class EhssSimCliFailedMove : public EhssSimCli, public ::testing::WithParamInterface<Obstacle> {};

TEST_P(EhssSimCliFailedMove, KeepsTheTemporaryAndNamesItAndTheReason) {
  const Obstacle obstacle = GetParam();
  const Spawned s = spawn({"--case", "sine", "--duration", "1000", "--out", "trace.csv"}, folder_);
  const fs::path temporary = wait_for_temporary(folder_, 20'000);
  ASSERT_FALSE(temporary.empty()) << read_file(s.err_file);
  // After the start-up checks, something now stands where the partial file must go: a folder
  // (left alone), or a link into a folder that does not exist (rename() itself fails).
  if (std::string(obstacle.name) == "folder") fs::create_directories(folder_ / "trace.partial.csv" / "inside");
  else fs::create_symlink("missing/folder/p.csv", folder_ / "trace.partial.csv");
  ASSERT_EQ(::kill(s.pid, SIGTERM), 0);
  EXPECT_EQ(wait_for(s), 128 + SIGTERM);
  const std::string err = read_file(s.err_file);
  EXPECT_NE(err.find(obstacle.reason), std::string::npos) << err;
  EXPECT_EQ(err.find("Success"), std::string::npos) << err;
  EXPECT_NE(err.find("the data are kept in '" + temporary.filename().string() + "'"), std::string::npos) << err;
  ASSERT_TRUE(fs::is_regular_file(temporary));
  expect_partial_trace(read_file(temporary), kTraceColumns, "interrupted by SIGTERM");
  if (std::string(obstacle.name) == "folder") {
    EXPECT_TRUE(fs::is_directory(folder_ / "trace.partial.csv" / "inside"));
  }
}

INSTANTIATE_TEST_SUITE_P(Obstacles, EhssSimCliFailedMove,
                         ::testing::Values(Obstacle{"folder", "'trace.partial.csv' is a folder"},
                                           Obstacle{"dangling_link", "No such file or directory"}),
                         [](const ::testing::TestParamInfo<Obstacle>& info) { return std::string(info.param.name); });


// ---- Scenario files -------------------------------------------------------------------------

void write_text(const fs::path& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

TEST_F(EhssSimCli, PrintScenarioReadBackIsTheDefaultsAndRunsTheSameTrace) {
  const Result printed = run("--print-scenario", folder_);
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  EXPECT_NE(printed.out.find("[plant]"), std::string::npos);
  EXPECT_NE(printed.out.find("mass_kg = 3.3  # m"), std::string::npos) << printed.out;
  EXPECT_EQ(files_in_folder(), 0u);  // stdout only
  write_text(folder_ / "defaults.toml", printed.out);
  const Result again = run("--scenario defaults.toml --print-scenario", folder_);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.out, printed.out);
  ASSERT_EQ(run("--duration 0.05 --out plain.csv", folder_).exit_code, 0);
  const Result from_file = run("--scenario defaults.toml --duration 0.05 --out file.csv", folder_);
  ASSERT_EQ(from_file.exit_code, 0) << from_file.err;
  EXPECT_EQ(read_file(folder_ / "file.csv"), read_file(folder_ / "plain.csv"));
}

TEST_F(EhssSimCli, FlagsGivenOverrideTheScenarioFile) {
  write_text(folder_ / "rig.toml",
             "[reference]\ncase = \"sine\"\n[plant]\nmass_kg = 6.6\n[controller]\ngamma = 0.5\n"
             "[simulation]\nduration_s = 0.02\n");
  const Result r = run("--scenario rig.toml --gamma 2 --print-scenario", folder_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("gamma = 2.0"), std::string::npos) << r.out;      // the flag
  EXPECT_NE(r.out.find("mass_kg = 6.6"), std::string::npos) << r.out;    // the file
  EXPECT_NE(r.out.find("duration_s = 0.02"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("case = \"sine\""), std::string::npos) << r.out;
  // --case replaces the file's case; the file's duration stays.
  const Result step = run("--scenario rig.toml --case step --out step.csv", folder_);
  ASSERT_EQ(step.exit_code, 0) << step.err;
  EXPECT_EQ(lines_of(read_file(folder_ / "step.csv")).size(), 22u);  // header + 0.02 s at 1 ms
  EXPECT_NE(step.err.find("step case"), std::string::npos) << step.err;
  // The output's default name follows the file's case.
  ASSERT_EQ(run("--scenario rig.toml", folder_).exit_code, 0);
  EXPECT_TRUE(fs::exists(folder_ / "ehss_sine.csv"));
}

TEST_F(EhssSimCli, AHeavierRigFromAFileChangesTheTrace) {
  write_text(folder_ / "heavy.toml", "[plant]\nmass_kg = 6.6\n");
  ASSERT_EQ(run("--duration 0.05 --out thesis.csv", folder_).exit_code, 0);
  ASSERT_EQ(run("--scenario heavy.toml --duration 0.05 --out heavy.csv", folder_).exit_code, 0);
  const std::vector<std::string> thesis = lines_of(read_file(folder_ / "thesis.csv"));
  const std::vector<std::string> heavy = lines_of(read_file(folder_ / "heavy.csv"));
  ASSERT_EQ(thesis.size(), heavy.size());
  EXPECT_EQ(thesis.front(), heavy.front());
  EXPECT_NE(thesis.back(), heavy.back());
}

struct BadScenario {
  const char* name;
  const char* text;       // of rig.toml
  const char* arguments;  // after --scenario rig.toml
  const char* message;    // what the one line must contain
};

void PrintTo(const BadScenario& bad, std::ostream* os) { *os << bad.name; }

class EhssSimCliBadScenario : public EhssSimCli, public ::testing::WithParamInterface<BadScenario> {};

TEST_P(EhssSimCliBadScenario, ExitsTwoWithOneLineNamingThePlaceAndWritesNothing) {
  const BadScenario bad = GetParam();
  write_text(folder_ / "rig.toml", bad.text);
  const Result r = run(std::string("--scenario rig.toml --duration 0.01 --out a.csv ") + bad.arguments, folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find(bad.message), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(files_in_folder(), 1u);  // rig.toml alone
}

INSTANTIATE_TEST_SUITE_P(
    ScenarioFiles, EhssSimCliBadScenario,
    ::testing::Values(
        BadScenario{"mass_negative", "[plant]\nmass_kg = -3.3\n", "",
                    "ehss_sim: error: --scenario: rig.toml:2:11: plant.mass_kg: EHSS parameter mass_kg must be positive"},
        BadScenario{"area_zero", "[plant]\nram_area_m2 = 0\n", "", "rig.toml:2:15: plant.ram_area_m2"},
        BadScenario{"supply_pressure_zero", "[plant]\nsupply_pressure_pa = 0.0\n", "", "rig.toml:2:22: plant.supply_pressure_pa"},
        BadScenario{"typo", "[plant]\nmass_kgg = 3.3\n", "", "rig.toml:2:1: plant.mass_kgg: unknown key (did you mean plant.mass_kg?)"},
        BadScenario{"syntax", "[plant]\nmass_kg = \n", "", "--scenario: rig.toml:2:"},
        // A file valid alone, made invalid by a flag: the flag is named.
        BadScenario{"flag_conflicts_with_file", "[sampling]\nsample_rate_hz = 5000.0\nnoise = true\n",
                    "--sample-rate 0", "rig.toml:3:9: sampling.noise: measurement noise needs a sample rate"},
        BadScenario{"flag_needs_what_the_file_lacks", "[controller]\ngamma = 0.5\n", "--noise on",
                    "--noise: measurement noise needs a sample rate"},
        BadScenario{"print_with_out", "", "--print-scenario", "--print-scenario: writes to stdout"}),
    [](const ::testing::TestParamInfo<BadScenario>& info) { return std::string(info.param.name); });

TEST_F(EhssSimCli, AMissingScenarioFileExitsTwoNamingIt) {
  const Result r = run("--scenario none.toml --out a.csv", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--scenario: none.toml: cannot open"), std::string::npos) << r.err;
  EXPECT_EQ(files_in_folder(), 0u);
}

TEST_F(EhssSimCli, AnEndlessScenarioFileIsRefusedNotRead) {
  const Result r = run("--scenario /dev/zero --out a.csv", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--scenario: /dev/zero: larger than 1 MiB"), std::string::npos) << r.err;
  EXPECT_EQ(files_in_folder(), 0u);
}

TEST_F(EhssSimCli, PrintScenarioToAFullDeviceExitsThree) {
  const Result r = run("--print-scenario >/dev/full", folder_);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("--print-scenario: writing to stdout failed"), std::string::npos) << r.err;
}

}  // namespace

// ---- Hardening III (issue 24) ------------------------------------------------------------------

// The files of `folder` but the test's own (its inputs and the captured output streams).
std::vector<std::string> outputs_in(const fs::path& folder, const std::vector<std::string>& inputs) {
  std::vector<std::string> found;
  for (const auto& entry : fs::directory_iterator(folder)) {
    const std::string name = entry.path().filename().string();
    if (name == ".stdout" || name == ".stderr" || std::find(inputs.begin(), inputs.end(), name) != inputs.end())
      continue;
    found.push_back(name);
  }
  return found;
}

struct DeepFile {
  const char* name;
  std::string text;
};

void PrintTo(const DeepFile& p, std::ostream* os) { *os << p.name; }

std::string repeated(const std::string& piece, int count) {
  std::string text;
  for (int i = 0; i < count; ++i) text += piece;
  return text;
}

class EhssSimCliDeepScenario : public EhssSimCli, public ::testing::WithParamInterface<DeepFile> {};

// 50,000 levels overflowed the TOML parser's stack (SIGSEGV); the file is refused before parsing.
TEST_P(EhssSimCliDeepScenario, IsRefusedWithExitTwoNamingThePlace) {
  write_text(folder_ / "deep.toml", GetParam().text);
  const Result r = run("--scenario deep.toml --out a.csv", folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.err.rfind("ehss_sim: error: --scenario: deep.toml:", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("nested more than 32 levels deep"), std::string::npos) << r.err;
  EXPECT_EQ(lines_of(r.err).size(), 1u);
  EXPECT_TRUE(outputs_in(folder_, {"deep.toml"}).empty());
}

INSTANTIATE_TEST_SUITE_P(
    Nesting, EhssSimCliDeepScenario,
    ::testing::Values(DeepFile{"dotted_key", "a" + repeated(".a", 50'000) + " = 1\n"},
                      DeepFile{"table_header", "[a" + repeated(".a", 50'000) + "]\n"},
                      DeepFile{"arrays", "x = " + repeated("[", 50'000) + repeated("]", 50'000) + "\n"},
                      DeepFile{"inline_tables", "x = " + repeated("{a = ", 50'000) + "1" + repeated("}", 50'000) + "\n"},
                      DeepFile{"just_too_deep", "[plant]\nx" + repeated(".x", 33) + " = 1\n"}),
    [](const ::testing::TestParamInfo<DeepFile>& info) { return std::string(info.param.name); });

TEST_F(EhssSimCli, NestingWithinTheBoundStillReachesTheParser) {
  // 32 dots, strings holding brackets and dots, a comment: the scan lets them through, and the
  // reader names the unknown key (not the depth).
  write_text(folder_ / "ok.toml", "# [[[ a.b.c\n[plant]\nx" + repeated(".x", 31) +
                                      " = \"[[[{{{.\\\"...\"\n");
  const Result r = run("--scenario ok.toml --out a.csv", folder_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.find("nested"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unknown"), std::string::npos) << r.err;
}

// `ulimit -f 1`: the write fails with EFBIG (exit 3), not death by SIGXFSZ.
TEST_F(EhssSimCli, PrintScenarioUnderAFileSizeLimitExitsThree) {
  const Spawned s = spawn({"--print-scenario"}, folder_, 1024);
  EXPECT_EQ(wait_for(s), 3);
  const std::string err = read_file(s.err_file);
  EXPECT_NE(err.find("--print-scenario: writing to stdout failed"), std::string::npos) << err;
}

struct ModesRun {
  const char* name;
  std::vector<std::string> arguments;
  int signal_number;
};

void PrintTo(const ModesRun& p, std::ostream* os) { *os << p.name; }

class EhssSimCliModesSignal : public EhssSimCli, public ::testing::WithParamInterface<ModesRun> {};

TEST_P(EhssSimCliModesSignal, LeavesNoTemporaryOfTheModesFile) {
  std::vector<std::string> arguments = GetParam().arguments;
  arguments.insert(arguments.end(), {"--out", "trace.csv", "--modes", "modes.csv"});
  const Spawned s = spawn(arguments, folder_);
  ASSERT_FALSE(wait_for_temporary(folder_, 20'000).empty()) << read_file(s.err_file);
  ASSERT_EQ(::kill(s.pid, GetParam().signal_number), 0);
  EXPECT_EQ(wait_for(s), 128 + GetParam().signal_number);
  EXPECT_TRUE(temporaries_in(folder_).empty());
  EXPECT_FALSE(fs::exists(folder_ / "modes.csv"));
  EXPECT_TRUE(fs::exists(folder_ / "trace.partial.csv"));
}

INSTANTIATE_TEST_SUITE_P(
    Signals, EhssSimCliModesSignal,
    ::testing::Values(ModesRun{"continuous_SIGINT", {"--case", "sine", "--duration", "1000"}, SIGINT},
                      ModesRun{"continuous_SIGTERM", {"--case", "sine", "--duration", "1000"}, SIGTERM},
                      ModesRun{"continuous_SIGHUP", {"--case", "sine", "--duration", "1000"}, SIGHUP},
                      ModesRun{"sampled_SIGTERM",
                               {"--case", "sine", "--duration", "1000", "--design", "modular", "--sample-rate", "5000",
                                "--output-step", "1e-3"},
                               SIGTERM}),
    [](const ::testing::TestParamInfo<ModesRun>& info) { return std::string(info.param.name); });

TEST_F(EhssSimCli, ASampledRunBeyondTheSampleLimitIsRefusedBeforeItStarts) {
  const Result r = run("--sample-rate 1e12 --duration 0.02 --out t.csv", folder_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("ehss_sim: error: --max-samples: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("2e+10 samples"), std::string::npos) << r.err;
  EXPECT_TRUE(outputs_in(folder_, {}).empty());
  // The limit is the caller's to raise; at the limit the run is accepted.
  EXPECT_EQ(run("--sample-rate 1000 --duration 0.02 --max-samples 20 --out t.csv", folder_).exit_code, 2);
  EXPECT_EQ(run("--sample-rate 1000 --duration 0.02 --max-samples 21 --out t.csv", folder_).exit_code, 0);
}

// One output step of 500 s holds 5e7 samples (minutes of work): a stop request must not wait for
// the next row.
TEST_F(EhssSimCli, ASignalStopsASampledRunWithinASampleNotAtTheNextRow) {
  const Spawned s = spawn({"--case", "sine", "--gamma", "0", "--sample-rate", "100000", "--duration", "900",
                           "--output-step", "500", "--out", "trace.csv"},
                          folder_);
  ASSERT_FALSE(wait_for_temporary(folder_, 0).empty()) << read_file(s.err_file);  // the run has begun
  std::this_thread::sleep_for(std::chrono::milliseconds(500));                    // inside its first step
  ASSERT_EQ(::kill(s.pid, SIGTERM), 0);
  // A guard, not a timing assertion: before the fix the run went on for minutes.
  int status = 0;
  bool ended = false;
  for (int i = 0; i < 600 && !ended; ++i) {
    ended = ::waitpid(s.pid, &status, WNOHANG) == s.pid;
    if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (!ended) ::kill(s.pid, SIGKILL);
  if (s.reader && s.reader->joinable()) {
    if (!ended) ::waitpid(s.pid, &status, 0);
    s.reader->join();
  }
  ASSERT_TRUE(ended) << "the run did not stop within 60 s of SIGTERM";
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGTERM);
  EXPECT_TRUE(temporaries_in(folder_).empty());
  expect_partial_trace(read_file(folder_ / "trace.partial.csv"), kTraceColumns + 1 + 3, "interrupted by SIGTERM");
}

struct Clash {
  const char* name;
  const char* arguments;
  const char* message;  // the start of stderr
};

void PrintTo(const Clash& p, std::ostream* os) { *os << p.name; }

class EhssSimCliOutputClash : public EhssSimCli, public ::testing::WithParamInterface<Clash> {};

TEST_P(EhssSimCliOutputClash, IsRefusedAndNoFileIsTouched) {
  write_text(folder_ / "x.csv", "earlier trace\n");
  write_text(folder_ / "s.toml", "[simulation]\nduration_s = 0.01\n");
  fs::create_symlink("x.csv", folder_ / "link.csv");
  fs::create_hard_link(folder_ / "x.csv", folder_ / "hard.csv");
  const Result r = run(GetParam().arguments, folder_);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.err.rfind(std::string("ehss_sim: error: ") + GetParam().message, 0), 0u) << r.err;
  EXPECT_EQ(read_file(folder_ / "x.csv"), "earlier trace\n");
  EXPECT_EQ(read_file(folder_ / "s.toml"), "[simulation]\nduration_s = 0.01\n");
  EXPECT_TRUE(outputs_in(folder_, {"x.csv", "s.toml", "link.csv", "hard.csv"}).empty());
}

INSTANTIATE_TEST_SUITE_P(
    Outputs, EhssSimCliOutputClash,
    ::testing::Values(Clash{"same_name", "--duration 0.01 --modes x.csv --out x.csv", "--modes: 'x.csv' is the file --out"},
                      Clash{"symlink", "--duration 0.01 --modes link.csv --out x.csv", "--modes: 'link.csv' is the file"},
                      Clash{"hard_link", "--duration 0.01 --modes hard.csv --out x.csv", "--modes: 'hard.csv' is the file"},
                      Clash{"default_output", "--duration 0.01 --modes ehss_step.csv", "--modes: 'ehss_step.csv' is the file"},
                      Clash{"partial_of_out", "--duration 0.01 --modes x.partial.csv --out x.csv",
                            "--modes: 'x.partial.csv' is where --out keeps"},
                      Clash{"out_is_scenario", "--scenario s.toml --out s.toml", "--out: 's.toml' is the --scenario file"},
                      Clash{"modes_is_scenario", "--scenario s.toml --out y.csv --modes ./s.toml",
                            "--modes: './s.toml' is the --scenario file"}),
    [](const ::testing::TestParamInfo<Clash>& info) { return std::string(info.param.name); });

// A file's value obeys the rule its flag obeys.
TEST_F(EhssSimCli, ScenarioFileValuesAreHeldToTheFlagsLimits) {
  const std::pair<const char*, const char*> cases[] = {
      {"[sampling]\nsample_rate_hz = 5000\ndelay_samples = 100000000\n",
       "sampling.delay_samples: must be an integer from 0 to 1000000"},
      {"[sampling]\nsample_rate_hz = 5000\ndelay_samples = 2147483647\n", "sampling.delay_samples: must be an integer"},
      {"[controller]\ngamma = 1e101\n", "controller.gamma: must be 0 or from 1e-100 to 1e+100"},
      {"[controller]\ngamma = 1e-300\n", "controller.gamma: must be 0 or from 1e-100 to 1e+100"},
      {"[controller]\ngamma = 1e-310\n", "controller.gamma: is out of range"},
      {"[plant]\nmass_kg = 4e-320\n", "plant.mass_kg: is out of range"}};
  for (const auto& [text, message] : cases) {
    write_text(folder_ / "s.toml", text);
    const Result r = run("--scenario s.toml --out t.csv", folder_);
    EXPECT_EQ(r.exit_code, 2) << text;
    EXPECT_NE(r.err.find(message), std::string::npos) << text << r.err;
    EXPECT_FALSE(fs::exists(folder_ / "t.csv"));
  }
  for (const char* flag : {"--gamma 1e101", "--gamma 1e-300", "--gamma 1e-310", "--delay-samples 1000001"}) {
    const Result r = run(std::string("--sample-rate 5000 --out t.csv ") + flag, folder_);
    EXPECT_EQ(r.exit_code, 2) << flag;
    EXPECT_EQ(r.err.rfind("ehss_sim: error: " + std::string(flag).substr(0, std::string(flag).find(' ')) + ": ", 0),
              0u)
        << r.err;
  }
}

TEST_F(EhssSimCli, NumbersAreReadOneWayOnEveryFlagAndInTheFile) {
  // Decimal only: no spaces, no sign on an unsigned count, no hex, no base prefixes.
  for (const char* bad : {"--seed ' -1'", "--seed -1", "--seed ' 1'", "--seed 9223372036854775808",
                          "--rtol ' 1e-8'", "--rtol 0x1p-20", "--rtol inf", "--duration 1e", "--max-steps 0x10",
                          "--max-steps 1.0", "--gains '100, 100,50,50,50'"}) {
    const Result r = run(std::string("--out t.csv ") + bad, folder_);
    EXPECT_EQ(r.exit_code, 2) << bad << r.err;
  }
  // A leading zero is still decimal.
  const Result printed = run("--max-steps 010 --print-scenario", folder_);
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  EXPECT_NE(printed.out.find("max_steps_per_output = 10 "), std::string::npos);
  // The largest seed a flag takes is written to a file and read back as it was.
  const Result largest = run("--seed 9223372036854775807 --print-scenario", folder_);
  ASSERT_EQ(largest.exit_code, 0) << largest.err;
  EXPECT_NE(largest.out.find("seed = 9223372036854775807"), std::string::npos);
  write_text(folder_ / "s.toml", largest.out);
  const Result again = run("--scenario s.toml --print-scenario", folder_);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.out, largest.out);
}

// Whatever stderr shows of the user's input: no byte a terminal acts on, and a bounded line.
void expect_terminal_safe(const std::string& err) {
  for (std::size_t i = 0; i < err.size(); ++i) {
    const auto byte = static_cast<unsigned char>(err[i]);
    ASSERT_FALSE((byte < 0x20 && byte != '\n') || byte == 0x7f) << "raw control byte " << int(byte) << " at " << i;
  }
  EXPECT_EQ(err.find("\xe2\x80\xae"), std::string::npos);  // U+202E, right-to-left override
  EXPECT_EQ(err.find("\xc2\x9b"), std::string::npos);      // U+009B, a C1 control sequence introducer
}

TEST_F(EhssSimCli, MessagesShowTheUsersInputEscapedAndCut) {
  const Result r = run("--case \"$(printf 'st\\033[31mep\\007\\342\\200\\256\\302\\233')\" --out a.csv", folder_);
  EXPECT_EQ(r.exit_code, 2);
  expect_terminal_safe(r.err);
  EXPECT_NE(r.err.find("st\\x1b[31mep\\x07\\u{202e}\\u{009b}"), std::string::npos) << r.err;
  // A 500 KB key in a scenario file comes back as one line of at most a few KB.
  write_text(folder_ / "s.toml", "[plant]\n\"" + std::string(500'000, 'k') + "\\u001b\" = 1\n");
  const Result key = run("--scenario s.toml --out a.csv", folder_);
  EXPECT_EQ(key.exit_code, 2);
  expect_terminal_safe(key.err);
  EXPECT_EQ(lines_of(key.err).size(), 1u);
  EXPECT_LT(key.err.size(), 4096u);
  EXPECT_NE(key.err.find("bytes not shown"), std::string::npos);
  EXPECT_NE(key.err.find("s.toml:2:1: plant.kkk"), std::string::npos) << key.err.substr(0, 200);
  // Invalid UTF-8 in a file name is shown byte by byte.
  const Result name = run("--scenario \"$(printf 'a\\377b.toml')\" --out a.csv", folder_);
  EXPECT_EQ(name.exit_code, 2);
  EXPECT_NE(name.err.find("a\\xffb.toml"), std::string::npos) << name.err;
}
