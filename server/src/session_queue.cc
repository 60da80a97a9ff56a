#include "xins/server/session_queue.h"

#include <boost/asio/post.hpp>
#include <utility>

namespace xins::server {
namespace {

thread_local bool in_search_lane = false;

}  // namespace

bool SessionLanes::InSearchLane() { return in_search_lane; }

SessionLanes::SessionLanes(boost::asio::thread_pool* workers, int search_threads)
    : workers_(workers) {
  if (search_threads > 0) {
    search_ = std::make_unique<boost::asio::thread_pool>(static_cast<size_t>(search_threads));
  }
}

SessionLanes::~SessionLanes() {
  Drain();
  if (search_) search_->join();
}

void SessionLanes::Drain() {
  std::unique_lock<std::mutex> lock(mu_);
  idle_.wait(lock, [&] { return busy_ == 0; });
}

void SessionLanes::Busy() {
  std::lock_guard<std::mutex> lock(mu_);
  ++busy_;
}

void SessionLanes::Idle() {
  std::lock_guard<std::mutex> lock(mu_);
  if (--busy_ == 0) idle_.notify_all();
}

void SessionQueue::Post(std::function<void()> task, std::function<bool()> searches) {
  bool first;
  {
    std::lock_guard<std::mutex> lock(mu_);
    tasks_.push_back({std::move(task), std::move(searches)});
    first = tasks_.size() == 1;
  }
  if (first) {
    lanes_->Busy();
    Schedule(true);
  }
}

void SessionQueue::Schedule(bool worker) {
  if (worker) {
    boost::asio::post(*lanes_->workers(), [self = shared_from_this()] { self->RunFront(false); });
  } else {
    boost::asio::post(*lanes_->search(), [self = shared_from_this()] {
      in_search_lane = true;
      self->RunFront(true);
      in_search_lane = false;
    });
  }
}

void SessionQueue::RunFront(bool on_search_lane) {
  Task* front;
  {
    std::lock_guard<std::mutex> lock(mu_);
    front = &tasks_.front();  // stays put: Post only appends (deque references survive that)
  }
  if (!on_search_lane && lanes_->search() && front->searches && front->searches()) {
    Schedule(false);
    return;
  }
  front->run();
  Task done;
  bool more;
  {
    std::lock_guard<std::mutex> lock(mu_);
    done = std::move(tasks_.front());
    tasks_.pop_front();
    more = !tasks_.empty();
  }
  // Its captures (perhaps the session's last reference, whose destructor posts the device-state
  // write to the workers) go before this queue counts as idle, so Drain waits for that post.
  done = Task();
  if (more) {
    Schedule(true);
  } else {
    lanes_->Idle();
  }
}

}  // namespace xins::server
