#pragma once
// nimbus's one door to parallelism. Every parallel loop in the libraries goes
// through parallelFor(), every thread count through ThreadArena, and every
// per-worker scratch through PerWorker<T>. Nothing else includes oneTBB.
//
// Contract for loop bodies (what keeps images bit-identical across thread
// counts and tile sizes): a body may write only what its own indices own,
// and may read shared state that no body writes; it must not depend on how
// the index range is chunked or on which worker runs a chunk. Per-worker
// scratch (PerWorker) holds buffers and counters only, never results that
// reach the image.
//
// Two backends, chosen at build time:
//  - oneTBB (the default): parallelFor is tbb::parallel_for over a
//    blocked_range, ThreadArena a tbb::task_arena, PerWorker an
//    enumerable_thread_specific.
//  - std::thread (NIMBUS_PARALLEL_STD_THREADS, set by the ThreadSanitizer
//    build, scripts/tsan.sh): each loop starts its workers as std::threads,
//    hands out chunks through one atomic counter and joins them. Debian's
//    oneTBB is not built for TSan, so TSan cannot see the synchronisation
//    inside it and reports false races on every loop; with std::thread
//    every edge (spawn, the counter, join) is visible to TSan, so what it
//    reports is a real race in nimbus's own bodies and data. The bodies and
//    the chunking rules are the same in both backends.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <utility>

#ifdef NIMBUS_PARALLEL_STD_THREADS
#include <atomic>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>
#else
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#endif

namespace nimbus {

// A half-open index range [begin(), end()) handed to a loop body.
struct IndexRange {
  int lo = 0, hi = 0;
  int begin() const { return lo; }
  int end() const { return hi; }
  int size() const { return hi - lo; }
};

// How [begin, end) is cut into chunks: Auto lets the scheduler choose chunks
// of at least `grain` indices; Simple gives chunks of at most `grain`
// (one tile per chunk, say, so that slow tiles balance).
enum class Partition { Auto, Simple };

// Whether this build runs loops on std::threads (the TSan build).
constexpr bool kStdThreadBackend =
#ifdef NIMBUS_PARALLEL_STD_THREADS
    true;
#else
    false;
#endif

#ifdef NIMBUS_PARALLEL_STD_THREADS

namespace detail {
// Workers of the innermost ThreadArena::execute on this thread (0: none).
inline thread_local int tlsArenaThreads = 0;
// This thread's worker index in the loop it runs (0 outside loops), and
// whether it is inside a loop: nested loops run serially on their caller.
inline thread_local int tlsWorker = 0;
inline thread_local bool tlsInLoop = false;
inline std::atomic<int> globalLimit{0};
}  // namespace detail

inline int defaultConcurrency() { return std::max(1, int(std::thread::hardware_concurrency())); }

// Workers a loop started now may use.
inline int currentConcurrency() {
  int n = detail::tlsArenaThreads > 0 ? detail::tlsArenaThreads : defaultConcurrency();
  const int limit = detail::globalLimit.load();
  if (limit > 0) n = std::min(n, limit);
  return std::max(1, n);
}

template <class Body>
void parallelFor(int begin, int end, int grain, const Body& body, Partition partition = Partition::Auto) {
  if (end <= begin) return;
  grain = std::max(1, grain);
  const int n = end - begin;
  int workers = detail::tlsInLoop ? 1 : currentConcurrency();
  const int chunk = partition == Partition::Simple ? grain : std::max(grain, (n + 4 * workers - 1) / (4 * workers));
  const int chunks = (n + chunk - 1) / chunk;
  workers = std::min(workers, chunks);
  auto run = [&](int c) { body(IndexRange{begin + c * chunk, std::min(end, begin + (c + 1) * chunk)}); };
  if (workers <= 1) {
    for (int c = 0; c < chunks; ++c) run(c);
    return;
  }
  std::atomic<int> next{0};
  std::mutex failureMutex;
  std::exception_ptr failure;
  const int arenaThreads = detail::tlsArenaThreads;
  auto work = [&](int worker) {
    const int savedWorker = detail::tlsWorker, savedArena = detail::tlsArenaThreads;
    detail::tlsWorker = worker;
    detail::tlsArenaThreads = arenaThreads;
    detail::tlsInLoop = true;
    try {
      // Relaxed: the counter only hands out chunks and publishes nothing,
      // so it gives TSan no happens-before edge between chunks that would
      // hide a race of one body with another.
      for (int c = next.fetch_add(1, std::memory_order_relaxed); c < chunks;
           c = next.fetch_add(1, std::memory_order_relaxed))
        run(c);
    } catch (...) {
      std::lock_guard<std::mutex> lock(failureMutex);
      if (!failure) failure = std::current_exception();
      next.store(chunks, std::memory_order_relaxed);
    }
    detail::tlsInLoop = false;
    detail::tlsWorker = savedWorker;
    detail::tlsArenaThreads = savedArena;
  };
  std::vector<std::thread> threads;
  threads.reserve(size_t(workers - 1));
  for (int w = 1; w < workers; ++w) threads.emplace_back(work, w);
  work(0);
  for (std::thread& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
}

// A fixed number of workers for the loops run inside execute().
class ThreadArena {
 public:
  explicit ThreadArena(int threads) : threads_(std::max(1, threads)) {}
  int threads() const { return threads_; }
  template <class F>
  void execute(F&& f) {
    const int saved = detail::tlsArenaThreads;
    detail::tlsArenaThreads = threads_;
    try {
      f();
    } catch (...) {
      detail::tlsArenaThreads = saved;
      throw;
    }
    detail::tlsArenaThreads = saved;
  }

 private:
  int threads_;
};

// One T per worker, created on first use and kept (a loop's worker w always
// gets the same T, so buffers are reused from loop to loop).
template <class T>
class PerWorker {
 public:
  T& local() {
    std::lock_guard<std::mutex> lock(mutex_);
    const size_t w = size_t(detail::tlsWorker);
    while (items_.size() <= w) items_.emplace_back(nullptr);
    if (!items_[w]) items_[w] = std::make_unique<T>();
    return *items_[w];
  }
  // Every T created so far; call between loops, not inside one.
  template <class F>
  void forEach(F&& f) {
    for (auto& item : items_)
      if (item) f(*item);
  }

 private:
  std::mutex mutex_;
  std::deque<std::unique_ptr<T>> items_;
};

// Caps the workers of every loop while it lives (tests and benchmarks).
class ParallelismLimit {
 public:
  explicit ParallelismLimit(int threads) : saved_(detail::globalLimit.exchange(std::max(1, threads))) {}
  ~ParallelismLimit() { detail::globalLimit.store(saved_); }
  ParallelismLimit(const ParallelismLimit&) = delete;
  ParallelismLimit& operator=(const ParallelismLimit&) = delete;

 private:
  int saved_;
};

#else  // oneTBB

inline int defaultConcurrency() { return std::max(1, tbb::info::default_concurrency()); }

template <class Body>
void parallelFor(int begin, int end, int grain, const Body& body, Partition partition = Partition::Auto) {
  if (end <= begin) return;
  const tbb::blocked_range<int> range(begin, end, size_t(std::max(1, grain)));
  auto chunk = [&](const tbb::blocked_range<int>& r) { body(IndexRange{r.begin(), r.end()}); };
  if (partition == Partition::Simple)
    tbb::parallel_for(range, chunk, tbb::simple_partitioner());
  else
    tbb::parallel_for(range, chunk);
}

class ThreadArena {
 public:
  explicit ThreadArena(int threads) : threads_(std::max(1, threads)), arena_(threads_) {}
  int threads() const { return threads_; }
  template <class F>
  void execute(F&& f) {
    arena_.execute(std::forward<F>(f));
  }

 private:
  int threads_;
  tbb::task_arena arena_;
};

template <class T>
class PerWorker {
 public:
  T& local() { return items_.local(); }
  template <class F>
  void forEach(F&& f) {
    for (T& item : items_) f(item);
  }

 private:
  tbb::enumerable_thread_specific<T> items_;
};

class ParallelismLimit {
 public:
  explicit ParallelismLimit(int threads)
      : control_(tbb::global_control::max_allowed_parallelism, size_t(std::max(1, threads))) {}

 private:
  tbb::global_control control_;
};

#endif

// A counter that many workers add to at a high rate (a volume's samples,
// once per ray): each thread adds to its own cache line, so the cores do
// not pass one line between them at every add; the total sums the shards.
// A line owned by one thread takes a plain load and store, not a locked
// add (three counters a ray cost about 1 % of a vtk-composite frame that
// way); threads past the kShards-th share one line and add atomically.
// Totals read between loops are exact; for counters and statistics only.
class ShardedCounter {
 public:
  void add(uint64_t n) const {
    const size_t id = threadId();
    if (id < kShards) {
      // This thread's own shard: no other thread writes it, so a load and a
      // store do (no locked read-modify-write).
      std::atomic<uint64_t>& v = shards_[id].value;
      v.store(v.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
    } else {
      overflow_.value.fetch_add(n, std::memory_order_relaxed);
    }
  }
  uint64_t total() const {
    uint64_t sum = overflow_.value.load(std::memory_order_relaxed);
    for (const Shard& s : shards_) sum += s.value.load(std::memory_order_relaxed);
    return sum;
  }

 private:
  static constexpr size_t kShards = 16;
  struct alignas(64) Shard {
    mutable std::atomic<uint64_t> value{0};
  };
  // Each thread's number, in the order threads first add to any counter:
  // the first kShards threads own a shard each, later ones share one.
  static size_t threadId() {
    static std::atomic<size_t> next{0};
    thread_local const size_t mine = next.fetch_add(1, std::memory_order_relaxed);
    return mine;
  }
  std::array<Shard, kShards> shards_;
  Shard overflow_;
};

}  // namespace nimbus
