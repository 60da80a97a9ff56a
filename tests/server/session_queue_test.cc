// Tests for server/src/session_queue.cc: a session's tasks run one at a time and in order
// whichever lane runs them, the searching ones on the search lane, the question
// asked at the task's turn, and Drain waiting for everything queued.
#include "xins/server/session_queue.h"

#include <array>
#include <atomic>
#include <chrono>
#include <boost/asio/thread_pool.hpp>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "gtest/gtest.h"

namespace xins::server {
namespace {

TEST(SessionQueueTest, TasksRunOneAtATimeInOrderAcrossBothLanes) {
  boost::asio::thread_pool workers(4);
  SessionLanes lanes(&workers, 2);
  constexpr int kQueues = 8, kTasks = 300;
  std::vector<std::shared_ptr<SessionQueue>> queues;
  std::vector<std::vector<int>> ran(kQueues);  // each written by its queue's tasks only
  std::array<std::atomic<int>, kQueues> running{};
  std::atomic<int> overlaps{0}, searched{0};
  for (int q = 0; q < kQueues; ++q) queues.push_back(std::make_shared<SessionQueue>(&lanes));
  // Two posting threads, each posting its half of every queue's tasks in turn.
  std::mutex post_mu;
  std::vector<int> next(kQueues, 0);
  auto poster = [&] {
    for (int k = 0; k < kQueues * kTasks / 2; ++k) {
      const int q = k % kQueues;
      std::lock_guard<std::mutex> lock(post_mu);  // a task's number = its place in the queue
      const int i = next[q]++;
      queues[q]->Post(
          [&, q, i] {
            if (running[q].fetch_add(1) != 0) ++overlaps;
            ran[q].push_back(i);
            searched += SessionLanes::InSearchLane();
            running[q].fetch_sub(1);
          },
          [i] { return i % 3 == 0; });
    }
  };
  std::thread a(poster), b(poster);
  a.join();
  b.join();
  lanes.Drain();
  EXPECT_EQ(overlaps.load(), 0);
  for (int q = 0; q < kQueues; ++q) {
    ASSERT_EQ(ran[q].size(), static_cast<size_t>(kTasks)) << q;
    for (int i = 0; i < kTasks; ++i) ASSERT_EQ(ran[q][i], i) << "queue " << q;
  }
  EXPECT_EQ(searched.load(), kQueues * kTasks / 3) << "tasks ran on the wrong lane";
  workers.join();
}

TEST(SessionQueueTest, TheQuestionIsAskedAfterTheTasksBeforeIt) {
  boost::asio::thread_pool workers(2);
  SessionLanes lanes(&workers, 1);
  auto queue = std::make_shared<SessionQueue>(&lanes);
  int state = 0;  // the session's state: set by the first task, read by the second's question
  bool asked_after = false;
  std::atomic<bool> second_in_lane{false};
  queue->Post([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    state = 1;
  });
  queue->Post([&] { second_in_lane = SessionLanes::InSearchLane(); },
              [&] {
                asked_after = state == 1;
                return state == 1;
              });
  lanes.Drain();
  EXPECT_TRUE(asked_after);
  EXPECT_TRUE(second_in_lane.load());
  workers.join();
}

TEST(SessionQueueTest, WithoutASearchLaneEverythingRunsOnTheWorkers) {
  boost::asio::thread_pool workers(2);
  SessionLanes lanes(&workers, 0);
  EXPECT_EQ(lanes.search(), nullptr);
  auto queue = std::make_shared<SessionQueue>(&lanes);
  std::atomic<bool> in_lane{true}, asked{false};
  queue->Post([&] { in_lane = SessionLanes::InSearchLane(); }, [&] {
    asked = true;
    return true;
  });
  lanes.Drain();
  EXPECT_FALSE(in_lane.load());
  EXPECT_FALSE(asked.load()) << "no lane to choose: the question is not asked";
  workers.join();
}

// What a task holds is released before the queue counts as idle: a session whose last
// reference a task held has run its destructor (which posts its device-state write) when
// Drain returns.
TEST(SessionQueueTest, DrainReturnsAfterTheTasksCapturesAreGone) {
  boost::asio::thread_pool workers(2);
  SessionLanes lanes(&workers, 1);
  std::atomic<bool> gone{false};
  class SetsOnDestruction {
   public:
    explicit SetsOnDestruction(std::atomic<bool>* gone) : gone_(gone) {}
    ~SetsOnDestruction() { *gone_ = true; }

   private:
    std::atomic<bool>* gone_;
  };
  auto queue = std::make_shared<SessionQueue>(&lanes);
  {
    auto held = std::make_shared<SetsOnDestruction>(&gone);
    queue->Post([held] { std::this_thread::sleep_for(std::chrono::milliseconds(20)); },
                [] { return true; });
  }
  EXPECT_FALSE(gone.load());
  lanes.Drain();
  EXPECT_TRUE(gone.load());
  workers.join();
}

}  // namespace
}  // namespace xins::server
