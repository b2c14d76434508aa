#include "fake_processor.h"

#include <sstream>
#include <thread>

#include "geneatlas/core/error.h"

namespace geneatlas::test {

pipeline::ImageProcessor fake_processor(std::map<int, int> level0_quads_by_section, std::chrono::milliseconds delay) {
  return [quads = std::move(level0_quads_by_section), delay](const pipeline::IngestJob& job,
                                                              std::span<const std::uint8_t> bytes) {
    std::this_thread::sleep_for(delay);
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    std::string kind;
    in >> kind;
    store::ImageEntry e;
    if (kind == "NOTBRAIN") {
      e.status = store::ImageStatus::failed;
      e.error = "no brain tissue found";
      return e;
    }
    int section = 0;
    unsigned seed = 0;
    if ((kind != "FAKE" && kind != "FLAG") || !(in >> section >> seed) || !quads.contains(section))
      throw Error(job.file.string() + ": not a readable image (damaged file)");
    e.section = section;
    e.status = store::ImageStatus::ok;
    if (kind == "FLAG") {
      std::string reason;
      std::getline(in >> std::ws, reason);
      e.status = store::ImageStatus::flagged;
      e.flags.push_back(reason);
    }
    e.fit = {{"seed", seed}};
    e.fit_error = 1.0 + seed % 7;
    e.counts = fake_counts(quads.at(section), seed);
    return e;
  };
}

}  // namespace geneatlas::test
