#include "tests/support/child_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <thread>

namespace predrecon::testing {

Child Spawn(const std::string& binary, const std::vector<std::string>& args) {
  int pipefd[2];
  if (pipe(pipefd) != 0) return Child{};
  Child child;
  child.pid = fork();
  if (child.pid == 0) {
    // A test that crashes (or is killed by ctest's timeout) takes its servers
    // with it instead of leaving them running.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    dup2(pipefd[1], 1);
    dup2(pipefd[1], 2);
    close(pipefd[0]);
    std::vector<std::string> copy = args;
    std::string bin = binary;
    std::vector<char*> argv{bin.data()};
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  close(pipefd[1]);
  child.out = pipefd[0];
  return child;
}

std::string ReadUntil(int fd, const std::regex& pattern, std::chrono::seconds timeout, std::smatch* match) {
  static thread_local std::string text;
  text.clear();
  const auto end = std::chrono::steady_clock::now() + timeout;
  char buf[512];
  while (std::chrono::steady_clock::now() < end) {
    if (std::regex_search(text, *match, pattern)) return text;
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = read(fd, buf, sizeof(buf));
    if (n <= 0) break;
    text.append(buf, n);
  }
  std::regex_search(text, *match, pattern);
  return text;
}

int WaitExit(pid_t pid, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

int RunToExit(const std::string& binary, const std::vector<std::string>& args, std::chrono::seconds timeout,
              std::string* output) {
  output->clear();
  Child child = Spawn(binary, args);
  if (child.pid <= 0) return -1;
  const auto end = std::chrono::steady_clock::now() + timeout;
  char buf[4096];
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{child.out, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = read(child.out, buf, sizeof(buf));
    if (n <= 0) break;  // the child closed its end: it has exited or is exiting
    output->append(buf, n);
  }
  close(child.out);
  const auto left = std::chrono::duration_cast<std::chrono::seconds>(end - std::chrono::steady_clock::now());
  return WaitExit(child.pid, std::max(std::chrono::seconds(1), left));
}

std::string DrainOutput(int fd) {
  std::string text;
  char buf[512];
  ssize_t n;
  fcntl(fd, F_SETFL, O_NONBLOCK);
  while ((n = read(fd, buf, sizeof(buf))) > 0) text.append(buf, n);
  return text;
}

}  // namespace predrecon::testing
