// How a session's work is scheduled: its tasks (batches, its device-state write) run one at a
// time, in the order posted, so that its engine is used by one thread at a time, like an asio
// strand; but a batch that will run the all-floor WiFi search (engine SessionEngine::MaySearch:
// a session's first scans, its recovery checks, every scan in wifi_only) runs on a search lane:
// a second pool with its own FIFO queue and as many threads as the workers.
//
// Why. That search costs about a millisecond; a batch without it, tens of microseconds. On one
// FIFO pool, every batch waits behind every search queued before it: when 500 sessions start
// together, their first scans (and, two seconds later, their first recovery checks) arrive
// within a second, and each such burst puts the batches of that second 100-300 ms late. With
// the lane, the workers' queue holds only the short tasks, and their threads, asleep most of
// the time, are the ones Linux's scheduler runs first when they wake, ahead of the searching
// threads. A session's later batches still wait for its own search (order), so the answers
// are the same as on one pool: scheduling changes when a task runs, never what it computes.
// The lane is not at a lower OS priority, nor smaller: a small lane starves under load
// (docs/tuning.md, "Search lane"). Figures: docs/results.md, "Load".
//
// Shutdown: Drain() waits until every queue is idle, before the worker pool is joined (a task
// on the search lane hands the queue back to the worker pool when it ends).
#ifndef XINS_SERVER_SESSION_QUEUE_H_
#define XINS_SERVER_SESSION_QUEUE_H_

#include <boost/asio/thread_pool.hpp>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>

namespace xins::server {

class SessionLanes {
 public:
  // `workers` runs every task but the searching ones; search_threads 0: no search lane (the
  // searching batches run on `workers` too, in their turn).
  SessionLanes(boost::asio::thread_pool* workers, int search_threads);
  ~SessionLanes();  // Drain(), then joins the search lane
  SessionLanes(const SessionLanes&) = delete;
  SessionLanes& operator=(const SessionLanes&) = delete;

  boost::asio::thread_pool* workers() const { return workers_; }
  // Null without a search lane.
  boost::asio::thread_pool* search() const { return search_.get(); }
  // Whether the calling thread is running a task of a search lane.
  static bool InSearchLane();
  // Blocks until no queue has a task queued or running.
  void Drain();

 private:
  friend class SessionQueue;
  void Busy();
  void Idle();

  boost::asio::thread_pool* const workers_;
  std::unique_ptr<boost::asio::thread_pool> search_;
  std::mutex mu_;
  std::condition_variable idle_;
  int busy_ = 0;  // queues with a task queued or running
};

class SessionQueue : public std::enable_shared_from_this<SessionQueue> {
 public:
  // `lanes` must outlive the queue's tasks.
  explicit SessionQueue(SessionLanes* lanes) : lanes_(lanes) {}

  // Runs `task` after every task posted before it. `searches`, when given, is asked on a
  // worker just before the task's turn (after the tasks before it ran, so it may read the
  // session's state); true runs the task on the search lane.
  void Post(std::function<void()> task, std::function<bool()> searches = nullptr);

 private:
  struct Task {
    std::function<void()> run;
    std::function<bool()> searches;
  };
  void Schedule(bool worker);
  void RunFront(bool on_search_lane);

  SessionLanes* const lanes_;
  std::mutex mu_;
  std::deque<Task> tasks_;  // the front one is queued on a pool or running
};

}  // namespace xins::server

#endif  // XINS_SERVER_SESSION_QUEUE_H_
