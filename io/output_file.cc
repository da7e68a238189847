#include "io/output_file.h"

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "absl/strings/str_cat.h"

namespace neuropose::io {
namespace {

std::string ErrnoText(int error) { return std::strerror(error); }

// Temporary files of outputs not yet committed, for the handler of SIGINT, SIGTERM and SIGHUP:
// a fixed table (nothing is allocated in the handler), each slot claimed with a lock-free
// atomic. A killed run then leaves no NAME.tmp-XXXXXX behind (SIGKILL still can).
constexpr int kPendingSlots = 32;
constexpr size_t kPendingPathBytes = 4096;
enum SlotState : int { kFree = 0, kClaimed = 1, kPending = 2 };
struct PendingTemporary {
  std::atomic<int> state{kFree};
  char path[kPendingPathBytes];
};
PendingTemporary pending_temporaries[kPendingSlots];

extern "C" void RemovePendingTemporaries(int signal) {
  for (PendingTemporary& slot : pending_temporaries) {
    if (slot.state.load() == kPending) ::unlink(slot.path);
  }
  std::signal(signal, SIG_DFL);
  std::raise(signal);  // die of the signal, as without the handler
}

// Installs the handler where the signal still has its default action (never over another's).
void InstallCleanupHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (const int signal : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction current;
      if (::sigaction(signal, nullptr, &current) != 0 || current.sa_handler != SIG_DFL) continue;
      struct sigaction action = {};
      action.sa_handler = RemovePendingTemporaries;
      sigemptyset(&action.sa_mask);
      ::sigaction(signal, &action, nullptr);
    }
  });
}

// The slot now holding `path`, or -1 (table full or path too long: not removed on a signal).
int RegisterPending(const std::string& path) {
  if (path.size() >= kPendingPathBytes) return -1;
  InstallCleanupHandlers();
  for (int i = 0; i < kPendingSlots; ++i) {
    int expected = kFree;
    if (pending_temporaries[i].state.compare_exchange_strong(expected, kClaimed)) {
      std::memcpy(pending_temporaries[i].path, path.c_str(), path.size() + 1);
      pending_temporaries[i].state.store(kPending);
      return i;
    }
  }
  return -1;
}

void UnregisterPending(int slot) {
  if (slot >= 0) pending_temporaries[slot].state.store(kFree);
}

struct FileId {
  dev_t device;
  ino_t inode;
  bool operator==(const FileId&) const = default;
};

std::optional<FileId> IdOf(const std::string& path) {
  struct stat info;
  if (::stat(path.c_str(), &info) != 0) return std::nullopt;
  return FileId{info.st_dev, info.st_ino};
}

std::string Normalized(const std::string& path) {
  std::error_code error;
  std::filesystem::path normal = std::filesystem::weakly_canonical(path, error);
  return error ? std::filesystem::path(path).lexically_normal().string() : normal.string();
}

}  // namespace

OutputFile::OutputFile(std::string path, std::string temporary, bool binary)
    : path_(std::move(path)), temporary_(std::move(temporary)) {
  const std::ios::openmode mode =
      std::ios::out | std::ios::trunc | (binary ? std::ios::binary : std::ios::openmode{});
  out_.open(temporary_.empty() ? path_ : temporary_, mode);
}

absl::StatusOr<std::unique_ptr<OutputFile>> OutputFile::Open(const std::string& path, bool binary) {
  if (path.empty()) return absl::InvalidArgumentError("an output path is empty");
  struct stat info;
  const bool exists = ::stat(path.c_str(), &info) == 0;
  if (exists && S_ISDIR(info.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(path, " is a directory"));
  }
  std::string temporary;
  if (!exists || S_ISREG(info.st_mode)) {
    // Beside the target, so that the rename stays on one file system.
    std::string pattern = absl::StrCat(path, ".tmp-XXXXXX");
    const int fd = ::mkstemp(pattern.data());
    if (fd < 0) {
      return absl::UnavailableError(absl::StrCat("cannot write ", path, ": ", ErrnoText(errno)));
    }
    // mkstemp makes 0600: give the file the mode it would have had (the old file's, or the
    // umask's).
    mode_t mode = 0;
    if (exists) {
      mode = info.st_mode & 07777;
    } else {
      const mode_t mask = ::umask(0);
      ::umask(mask);
      mode = 0666 & ~mask;
    }
    ::fchmod(fd, mode);
    ::close(fd);
    temporary = std::move(pattern);
  }
  std::unique_ptr<OutputFile> file(new OutputFile(path, std::move(temporary), binary));
  if (!file->temporary_.empty()) file->pending_slot_ = RegisterPending(file->temporary_);
  if (!file->out_.is_open()) {
    return absl::UnavailableError(absl::StrCat("cannot write ", path, ": ", ErrnoText(errno)));
  }
  return file;
}

OutputFile::~OutputFile() {
  if (committed_ || temporary_.empty()) return;
  out_.close();
  ::unlink(temporary_.c_str());
  UnregisterPending(pending_slot_);
}

absl::Status OutputFile::Commit() {
  errno = 0;
  out_.flush();
  const bool written = static_cast<bool>(out_);
  out_.close();
  if (!written || !out_) {
    return absl::DataLossError(absl::StrCat(
        "writing ", path_, " failed", errno != 0 ? absl::StrCat(": ", ErrnoText(errno)) : ""));
  }
  if (!temporary_.empty() && std::rename(temporary_.c_str(), path_.c_str()) != 0) {
    return absl::DataLossError(
        absl::StrCat("cannot move ", temporary_, " to ", path_, ": ", ErrnoText(errno)));
  }
  committed_ = true;
  UnregisterPending(pending_slot_);
  return absl::OkStatus();
}

absl::Status CheckOutputsAreDistinct(
    const std::vector<std::pair<std::string, std::string>>& inputs,
    const std::vector<std::pair<std::string, std::string>>& outputs) {
  auto same = [](const std::string& a, const std::string& b) {
    const std::optional<FileId> id_a = IdOf(a);
    const std::optional<FileId> id_b = IdOf(b);
    if (id_a && id_b) return *id_a == *id_b;
    return Normalized(a) == Normalized(b);
  };
  for (size_t i = 0; i < outputs.size(); ++i) {
    const auto& [role, path] = outputs[i];
    if (path.empty()) continue;
    for (const auto& [input_role, input] : inputs) {
      if (!input.empty() && same(path, input)) {
        return absl::InvalidArgumentError(absl::StrCat(role, " ", path, " is the input (",
                                                       input_role, " ", input,
                                                       "): write to another file"));
      }
    }
    for (size_t j = 0; j < i; ++j) {
      const auto& [other_role, other] = outputs[j];
      if (!other.empty() && same(path, other)) {
        // Devices such as /dev/null may take two outputs.
        struct stat info;
        if (::stat(path.c_str(), &info) == 0 && !S_ISREG(info.st_mode)) continue;
        return absl::InvalidArgumentError(
            absl::StrCat(role, " and ", other_role, " name the same file, ", path));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace neuropose::io
