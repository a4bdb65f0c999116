#include "synth/export.h"

#include <nlohmann/json.hpp>

#include "devices/motion_file.h"

namespace efase::synth {

Status WriteSynthesis(const std::string& path, const Synthesis& synthesis) {
  return devices::WriteMotionFile(path, synthesis.take);
}

std::string SynthesisJson(const Synthesis& s, const std::string& out_path) {
  using nlohmann::json;
  json path = json::array();
  for (const ChosenNode& c : s.path) {
    json p = {{"index", c.index},
              {"phone", c.phone},
              {"start", c.start_s},
              {"end", c.end_s},
              {"target_emotion", c.target_emotion}};
    if (c.node != 0) {
      p["node"] = c.node;
      p["emotion"] = c.emotion;
      p["node_phone"] = c.node_phone;
      p["take"] = c.take;
      p["first_frame"] = c.first_frame;
      p["frames"] = c.frames;
      p["constrained"] = c.constrained;
      p["cost"] = {{"observation", c.observation},
                   {"emotion", c.emotion_cost},
                   {"transition", c.transition}};
    } else {
      p["node"] = nullptr;
      p["emotion"] = nullptr;
    }
    path.push_back(std::move(p));
  }
  const json report = {{"path", std::move(path)},
                       {"cost",
                        {{"total", s.cost.total},
                         {"transition", s.cost.transition},
                         {"smoothing", s.cost.smoothing},
                         {"position_velocity", s.cost.position_velocity},
                         {"observation", s.cost.observation},
                         {"emotion", s.cost.emotion}}},
                       {"timings",
                        {{"load_ms", s.timings.load_ms},
                         {"plan_ms", s.timings.plan_ms},
                         {"matrices_ms", s.timings.matrices_ms},
                         {"matrices_computed", s.timings.matrices_computed},
                         {"search", s.timings.search},
                         {"steps_computed", s.timings.steps_computed},
                         {"search_ms", s.timings.search_ms},
                         {"concat_ms", s.timings.concat_ms},
                         {"total_ms", s.timings.total_ms}}},
                       {"peak_rss_mb", s.timings.peak_rss_mb},
                       {"candidates", s.candidates},
                       {"frames", s.take.frames()},
                       {"rate", s.rate_hz},
                       {"warnings", s.warnings},
                       {"out", out_path}};
  return report.dump();
}

}  // namespace efase::synth
