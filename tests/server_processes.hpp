#pragma once
// The real binaries as child processes (build/server/srd-server, srd-router): started on a given
// address (127.0.0.1:0 by default), the bound one read from their "listening HOST:PORT" stdout
// line; waited for with a bound; and the srd CLI (or any command) with its exit code, stdout and
// stderr. Shared by the process, client, router, TLS, soak and bad-input tests and the benches.

#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace srd::test {

struct ServerProcess {
  pid_t pid = -1;
  std::string address;
};

// A process's resident set (VmRSS of /proc/PID/status), in MB; -1 when it cannot be read.
inline double rss_mb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return -1;
}

// Runs build/server/<binary> with `args` and reads its stdout until `lines` lines have come
// (`timeout_s` seconds at most); returns its pid and what it printed. Its stdout is closed then.
inline std::pair<pid_t, std::string> spawn_reading_lines(const std::string& binary, const std::vector<std::string>& args,
                                                         int lines, int timeout_s = 60) {
  const std::string path = std::string(SRD_BINARY_DIR) + "/server/" + binary;
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  int out[2];
  if (pipe(out) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(out[1], STDOUT_FILENO);
    close(out[0]);
    close(out[1]);
    execv(path.c_str(), argv.data());
    _exit(127);
  }
  close(out[1]);
  std::string text;
  pollfd p{out[0], POLLIN, 0};
  auto count = [&] { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); };
  while (count() < lines && poll(&p, 1, timeout_s * 1000) > 0) {
    char buf[256];
    const ssize_t n = read(out[0], buf, sizeof buf);
    if (n <= 0) break;
    text.append(buf, n);
  }
  close(out[0]);
  return {pid, text};
}

// Runs build/server/<binary> with `args` and reads "listening HOST:PORT" from its stdout
// (`timeout_s` seconds at most); a process that prints anything else is killed.
inline ServerProcess start_process(const std::string& binary, const std::vector<std::string>& args,
                                   int timeout_s = 60) {
  const auto [pid, line] = spawn_reading_lines(binary, args, 1, timeout_s);
  const std::string prefix = "listening ";
  if (line.rfind(prefix, 0) != 0) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    throw std::runtime_error(binary + " did not start: '" + line + "'");
  }
  return {pid, line.substr(prefix.size(), line.find('\n') - prefix.size())};
}

// srd-server on `listen` with a store at `db`, 2 workers, quiet, and `extra` options.
inline ServerProcess start_server(const std::string& db, const std::string& listen = "127.0.0.1:0",
                                  const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"--db", db, "--listen", listen, "--workers", "2", "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return start_process("srd-server", args);
}

// The exit code (128 + signal when killed), or -1 after `seconds` (then it is killed).
inline int wait_exit(pid_t pid, int seconds) {
  for (int i = 0; i < seconds * 20; ++i) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

// Kills a child still running (SIGKILL) and reaps it; for the tests' cleanup.
inline void reap(ServerProcess& p) {
  if (p.pid <= 0) return;
  kill(p.pid, SIGKILL);
  waitpid(p.pid, nullptr, 0);
  p.pid = -1;
}

struct CliRun {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs `command` through the shell, capturing stdout and stderr.
inline CliRun run_command(const std::string& command) {
  char err_path[] = "/tmp/srd-test-stderr-XXXXXX";
  const int fd = mkstemp(err_path);
  if (fd < 0) throw std::runtime_error("mkstemp failed");
  close(fd);
  CliRun r;
  FILE* pipe = popen((command + " 2>" + err_path).c_str(), "r");
  if (pipe) {
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) r.out.append(buf, n);
    const int status = pclose(pipe);
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::ifstream in(err_path);
  std::ostringstream err;
  err << in.rdbuf();
  r.err = err.str();
  std::remove(err_path);
  return r;
}

// The srd CLI of this build with `args` (a shell command line); `environment` ("NAME=value ...")
// prefixes the command.
inline CliRun srd_cli(const std::string& args, const std::string& environment = "") {
  return run_command((environment.empty() ? "" : environment + " ") + std::string(SRD_BINARY_DIR) + "/client/srd " + args);
}

}  // namespace srd::test
