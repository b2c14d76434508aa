#pragma once
// Progress of a long run over a known number of items: on a terminal a bar redrawn in
// place with the rate and the time left; otherwise one plain line per item, for logs.
#include <chrono>
#include <cstdio>
#include <string>

namespace geneatlas::pipeline {

class Progress {
 public:
  // `out` may be nullptr (silent). `label` names the items, e.g. "images".
  Progress(std::FILE* out, int total, std::string label);

  // One more item is done; `what` says which and how it went (a plain line shows it).
  // `counts_for_rate`: false for items that cost nothing (skipped), so the rate and the
  // time left describe the real work.
  void advance(const std::string& what, bool counts_for_rate = true);
  // Ends the bar's line.
  void finish();

  // "1m05s"-style duration.
  static std::string format_duration(double seconds);

 private:
  void draw(const std::string& what);

  std::FILE* out_;
  int total_;
  std::string label_;
  bool terminal_;
  int done_ = 0;
  int timed_ = 0;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace geneatlas::pipeline
