// The record trigger on the stage: the simulated pedal starts and stops takes from the
// simulated stream and marks moments of them; unplugged mid-take, the take goes on.

#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "preview/stage.h"

#include "store/store.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

using nlohmann::json;

void Sleep(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

bool Recording(const Stage& stage) { return stage.Report()["recording"]["active"] == true; }

TEST(StageTrigger, SimulatedPedalRecordsTakesAndUnpluggingKeepsTheTake) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  EventHub hub;
  Jobs jobs(hub);
  StageOptions o;
  o.db = db;
  o.device = "sim";
  o.trigger = "sim";
  auto opened = Stage::Open(o, hub, jobs);
  ASSERT_TRUE(opened.ok()) << opened.message();
  Stage& stage = **opened;
  ASSERT_TRUE(WaitFor([&] { return stage.Report()["device"]["connected"] == true; }, 10));
  devices::SimulatedTrigger* pedal = stage.simulated_trigger();
  ASSERT_NE(pedal, nullptr);
  RecordRequest armed;
  armed.meta.id = "pedal";
  armed.meta.sentence_id = "s700";
  armed.meta.emotion = devices::Emotion::kSad;
  stage.Arm(armed);
  EXPECT_EQ(stage.Report()["trigger"]["armed"], "pedal");

  pedal->Press(0);  // toggle: records the armed take
  ASSERT_TRUE(WaitFor([&] { return Recording(stage); }, 3));
  const auto started = std::chrono::steady_clock::now();
  EXPECT_EQ(stage.Report()["recording"]["take"], "pedal");
  Sleep(0.5);
  pedal->Press(1);  // a mark, half a second in
  Sleep(0.3);
  pedal->Unplug();  // the cable comes out mid-take
  Sleep(0.3);
  pedal->Press(0);  // lost: nothing is plugged in
  Sleep(0.5);
  EXPECT_TRUE(Recording(stage)) << "the take goes on without its pedal";
  EXPECT_EQ(stage.Report()["trigger"]["attached"], false);
  pedal->Plug();
  Sleep(0.2);
  pedal->Press(0);  // plugged back in: stops the take
  ASSERT_TRUE(WaitFor([&] { return !Recording(stage); }, 3));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  ASSERT_TRUE(jobs.WaitIdle(90));

  // A second press: the armed id is taken now, so the next free one; button 3 stops.
  pedal->Press(0);
  ASSERT_TRUE(WaitFor([&] { return Recording(stage); }, 3));
  EXPECT_EQ(stage.Report()["recording"]["take"], "pedal_2");
  Sleep(0.4);
  pedal->Press(2);
  ASSERT_TRUE(WaitFor([&] { return !Recording(stage); }, 3));
  ASSERT_TRUE(jobs.WaitIdle(90));

  auto store = store::Store::Open(db).value();
  const store::TakeRecord take = store->LoadTake("pedal").value();
  EXPECT_EQ(take.meta.sentence_id, "s700");
  ASSERT_TRUE(take.meta.emotion.has_value());
  EXPECT_EQ(*take.meta.emotion, devices::Emotion::kSad);
  EXPECT_NEAR(static_cast<double>(take.frames()) / 120, seconds, 0.6)
      << "every frame between the presses";
  std::string mark;
  for (const store::LogEntry& e : take.log) {
    if (e.step == "mark") mark = e.message;
  }
  ASSERT_FALSE(mark.empty());
  const double at = std::stod(mark.substr(mark.find("at ") + 3));
  EXPECT_NEAR(at, 0.5, 0.4) << mark;
  EXPECT_TRUE(store->HasTake("pedal_2").value());
  const devices::TriggerStatus st = pedal->status();
  EXPECT_EQ(st.presses, 5) << "the press while unplugged was lost";
  EXPECT_EQ(st.detaches, 1);
}

TEST(StageTrigger, UsbTriggerSpecs) {
  Result<devices::UsbTriggerOptions> o = devices::ParseUsbTrigger("usb:0c45:7403");
  ASSERT_TRUE(o.ok()) << o.message();
  EXPECT_EQ(o->vendor_id, 0x0c45);
  EXPECT_EQ(o->product_id, 0x7403);
  EXPECT_TRUE(o->keycodes.empty());
  o = devices::ParseUsbTrigger("usb:1a86:e026,keys=05,06,07,actions=start,stop,mark");
  ASSERT_TRUE(o.ok()) << o.message();
  EXPECT_EQ(o->keycodes, (std::vector<uint8_t>{5, 6, 7}));
  EXPECT_EQ(o->actions[1], devices::TriggerAction::kStop);
  for (const char* bad : {"usb:",
                          "usb:12345:1",
                          "usb:0c45",
                          "hid:0c45:7403",
                          "usb:0:0",
                          "usb:0c45:7403,keys=zz",
                          "usb:0c45:7403,actions=jump",
                          "usb:0c45:7403,keys=05,actions=start,stop",
                          "usb:0c45:7403,color=red"}) {
    EXPECT_FALSE(devices::ParseUsbTrigger(bad).ok()) << bad;
  }
  // The libusb path: it starts, finds no such pedal here and says it is not attached.
  Result<std::unique_ptr<devices::Trigger>> usb = devices::OpenUsbTrigger(*o);
  if (!usb.ok()) GTEST_SKIP() << "libusb cannot start here: " << usb.message();
  EXPECT_FALSE((*usb)->Next(0.3).has_value());
  EXPECT_FALSE((*usb)->status().attached);
}

}  // namespace
}  // namespace efase::preview
