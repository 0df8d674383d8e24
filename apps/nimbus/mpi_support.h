// `nimbus render` under `mpirun -np R` (OpenMPI; built in when CMake finds
// MPI): the ranks render the frames of one run between them.
//  - Static (the default): rank r renders every R-th frame of the run, from
//    its r-th.
//  - Dynamic (`--schedule dynamic`): rank 0 hands out the frames one at a
//    time, in order, to whichever rank asks (rank 0 renders too: a thread of
//    its own answers the requests; each rank asks for its
//    next frame before it renders the one it has, so the answer is waiting
//    when it is done).
// Rank 0 reports the progress of the whole job and gathers every rank's
// timings into one timings file. Each rank's worker threads are its share
// of the cores of its machine (unless --threads says otherwise).
//
// A process not started by mpirun (no OMPI_COMM_WORLD_SIZE or PMI_SIZE in
// its environment) never initialises MPI and is one rank of one.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <string>
#include <vector>

namespace nimbus::app {

struct Ranks {
  int rank = 0, size = 1;
  int localSize = 1;  // ranks on this machine
  bool mpi = false;
  bool threaded = false;  // MPI_THREAD_MULTIPLE: rank 0 answers requests on a thread
};

bool mpiCompiledIn();
// Initialises MPI when the process was started by mpirun.
Ranks startRanks();
// Every rank: MPI_Finalize (when started); `failed` on any rank aborts the job.
void finishRanks(const Ranks& r, bool failed);
void barrier(const Ranks& r);

// Frames for this rank: static, from its share; dynamic, from rank 0.
class FrameSource {
 public:
  FrameSource(const Ranks& r, bool dynamic, std::vector<size_t> frames);
  ~FrameSource();
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;
  // The next frame index for this rank; nullopt when there is none. Rank 0
  // answers the others' requests inside this call (and in done()).
  std::optional<size_t> next();
  // This rank finished `frame` (counted for rank 0's progress).
  void finished(size_t frame);
  // Rank 0: frames finished by every rank so far (its own and reported).
  size_t finishedAll();
  // Rank 0 waits for every rank's last request and report (calling
  // `progress` with the frames finished so far); the others return.
  void drain(const std::function<void(size_t)>& progress);

 private:
  void serve(bool block);
  bool allDone();
  Ranks ranks_;
  bool dynamic_;
  std::vector<size_t> frames_;
  size_t position_ = 0;  // static: this rank's; dynamic (rank 0): the run's
  std::optional<int64_t> prefetched_;
  bool requested_ = false;
  int released_ = 0;  // dynamic, rank 0: ranks told there is no more
  size_t finishedAll_ = 0, reportsExpected_ = 0, reportsSeen_ = 0;
  std::mutex mutex_;        // the above, between rank 0's render loop and its dispatcher
  std::thread dispatcher_;  // dynamic, rank 0
  std::atomic<bool> stop_{false};
};

// Rank 0 gets every rank's string (in rank order); the others get nothing.
std::vector<std::string> gatherOnRankZero(const Ranks& r, const std::string& mine);
// The total over the ranks, on every rank.
uint64_t sumOverRanks(const Ranks& r, uint64_t mine);

}  // namespace nimbus::app
