// SPDX-License-Identifier: Apache-2.0
// The results journal: O_APPEND + one write per line, so lines are whole and never lost in-process.
#include "server/results_journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace labelpose::server {

ResultsJournal::~ResultsJournal() { close(); }

Status ResultsJournal::open(const std::string& path) {
  close();
  if (path.empty()) return Status::Ok();
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (fd < 0)
    return Status::Fail("output.journal: cannot open '" + path + "': " + std::strerror(errno));
  fd_ = fd;
  path_ = path;
  return Status::Ok();
}

void ResultsJournal::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  path_.clear();
}

bool ResultsJournal::replaced() const {
  if (fd_ < 0) return false;
  struct stat by_path {};
  struct stat open_file {};
  if (::fstat(fd_, &open_file) != 0) return true;
  if (::stat(path_.c_str(), &by_path) != 0) return true;
  return by_path.st_dev != open_file.st_dev || by_path.st_ino != open_file.st_ino;
}

Status ResultsJournal::append(const std::string& json_object) {
  if (fd_ < 0) return Status::Ok();
  const std::string line = json_object + "\n";
  struct stat before {};
  const bool sized = ::fstat(fd_, &before) == 0;
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      // A line cut short by a full disk or a size limit is taken back: the journal only ever
      // holds whole lines (the next one would otherwise be glued onto the fragment).
      if (done > 0 && sized) (void)::ftruncate(fd_, before.st_size);
      return Status::Fail("journal '" + path_ + "': " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  return Status::Ok();
}

}  // namespace labelpose::server
