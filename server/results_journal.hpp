// SPDX-License-Identifier: Apache-2.0
// ResultsJournal: the JSON-lines record of every request (`output.journal`), flushed per line.
#pragma once

#include <cstdio>
#include <string>

#include "pipeline/result.hpp"

namespace labelpose::server {

/// Appends one JSON object per line. Each line is written with one write(2) on an O_APPEND
/// descriptor and nothing is buffered in the process, so a crash (or kill -9) loses no line that
/// append() returned from. Thread context: the pipeline worker (one writer).
class ResultsJournal {
 public:
  ResultsJournal() = default;
  ~ResultsJournal();
  ResultsJournal(const ResultsJournal&) = delete;
  ResultsJournal& operator=(const ResultsJournal&) = delete;

  /// Opens (creates, appends to) `path`; "" = no journal. Creates the parent directory.
  Status open(const std::string& path);
  void close();
  [[nodiscard]] bool is_open() const { return fd_ >= 0; }
  [[nodiscard]] const std::string& path() const { return path_; }

  /// `json_object` must be one line of JSON without the trailing newline.
  Status append(const std::string& json_object);
  /// True when path() no longer names the open file (removed, or renamed away by logrotate):
  /// lines appended now would go to a file nobody can find; open(path()) again first.
  [[nodiscard]] bool replaced() const;

 private:
  int fd_ = -1;
  std::string path_;
};

}  // namespace labelpose::server
