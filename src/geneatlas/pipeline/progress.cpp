#include "geneatlas/pipeline/progress.h"

#include <unistd.h>

#include <fmt/format.h>

namespace geneatlas::pipeline {

namespace {
constexpr int kBarWidth = 30;
constexpr auto kRedrawInterval = std::chrono::milliseconds(100);
}  // namespace

Progress::Progress(std::FILE* out, int total, std::string label)
    : out_(out), total_(total), label_(std::move(label)), terminal_(out != nullptr && isatty(fileno(out)) != 0) {}

std::string Progress::format_duration(double seconds) {
  const auto s = static_cast<long>(seconds + 0.5);
  if (s < 60) return fmt::format("{}s", s);
  if (s < 3600) return fmt::format("{}m{:02}s", s / 60, s % 60);
  return fmt::format("{}h{:02}m", s / 3600, (s / 60) % 60);
}

void Progress::advance(const std::string& what, bool counts_for_rate) {
  ++done_;
  if (counts_for_rate) ++timed_;
  draw(what);
}

void Progress::draw(const std::string& what) {
  if (out_ == nullptr) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double per_minute = elapsed > 0 ? 60.0 * timed_ / elapsed : 0.0;
  const int left = total_ - done_;
  const std::string eta = timed_ > 0 ? format_duration(left * elapsed / timed_) : "?";
  if (!terminal_) {
    std::fprintf(out_, "[%d/%d] %s (%.1f %s/min, %s left)\n", done_, total_, what.c_str(), per_minute,
                 label_.c_str(), eta.c_str());
    std::fflush(out_);
    return;
  }
  if (done_ < total_ && now - last_draw_ < kRedrawInterval) return;
  last_draw_ = now;
  const int filled = total_ > 0 ? kBarWidth * done_ / total_ : kBarWidth;
  std::string bar(filled, '#');
  bar.resize(kBarWidth, '.');
  std::fprintf(out_, "\r\033[K[%s] %d/%d %s  %.1f/min  ETA %s", bar.c_str(), done_, total_, label_.c_str(),
               per_minute, eta.c_str());
  std::fflush(out_);
}

void Progress::finish() {
  if (out_ != nullptr && terminal_) {
    std::fputc('\n', out_);
    std::fflush(out_);
  }
}

}  // namespace geneatlas::pipeline
