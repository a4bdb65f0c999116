// The event hub: every subscriber gets every event it asked for, in order; a subscriber that
// does not read loses its own oldest events and nobody else's; closing ends every wait.

#include "preview/events.h"

#include <thread>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase::preview {
namespace {

int CountEvents(const std::string& text) {
  int n = 0;
  for (size_t at = 0; (at = text.find("\n\n", at)) != std::string::npos; at += 2) ++n;
  return n;
}

TEST(EventHub, FansOutInOrderAndFilters) {
  EventHub hub;
  auto all = hub.Subscribe();
  auto frames = hub.Subscribe({"frame"});
  for (int i = 0; i < 5; ++i) hub.Publish("frame", "{\"i\":" + std::to_string(i) + "}");
  hub.Publish("status", "{}");
  std::string a, f;
  ASSERT_TRUE(all->Take(a, 1.0));
  ASSERT_TRUE(frames->Take(f, 1.0));
  EXPECT_EQ(CountEvents(a), 6);
  EXPECT_EQ(CountEvents(f), 5);
  EXPECT_EQ(f.find("event: status"), std::string::npos);
  EXPECT_LT(f.find("{\"i\":0}"), f.find("{\"i\":4}"));
  EXPECT_EQ(a.substr(0, a.find("\n\n") + 2), "event: frame\nid: 1\ndata: {\"i\":0}\n\n");
  EXPECT_EQ(hub.stats().subscribers, 2);
  EXPECT_EQ(hub.stats().published, 6);
}

TEST(EventHub, AFullQueueDropsItsOwnOldestEvents) {
  EventHub hub(1000);
  auto slow = hub.Subscribe();
  auto fast = hub.Subscribe();
  const std::string data(90, 'x');  // about 110 bytes an event with its framing
  std::string got;
  for (int i = 0; i < 100; ++i) {
    hub.Publish("frame", data);
    ASSERT_TRUE(fast->Take(got, 0.0));
  }
  EXPECT_EQ(CountEvents(got), 100);
  EXPECT_EQ(fast->dropped(), 0);
  std::string late;
  ASSERT_TRUE(slow->Take(late, 0.0));
  EXPECT_LE(late.size(), 1000u);
  EXPECT_EQ(slow->dropped() + CountEvents(late), 100);
  EXPECT_THAT(late, HasSubstr("id: 100\n"));  // the newest are kept
  EXPECT_EQ(hub.stats().dropped, slow->dropped());
}

TEST(EventHub, CloseEndsWaitsAndSubscriptionsLeave) {
  EventHub hub;
  auto sub = hub.Subscribe();
  std::thread waiter([&] {
    std::string s;
    EXPECT_FALSE(sub->Take(s, 10.0));
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  hub.Close();
  waiter.join();
  EXPECT_EQ(hub.stats().subscribers, 0);
  std::string s;
  EXPECT_FALSE(hub.Subscribe()->Take(s, 0.0));
  {
    EventHub other;
    { auto gone = other.Subscribe(); }
    EXPECT_EQ(other.stats().subscribers, 0);
  }
}

}  // namespace
}  // namespace efase::preview
