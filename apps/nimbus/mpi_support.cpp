#include "mpi_support.h"

#include <chrono>
#include <cstdlib>
#include <thread>

#ifdef NIMBUS_HAVE_MPI
#include <mpi.h>
#endif

namespace nimbus::app {

#ifdef NIMBUS_HAVE_MPI

namespace {
constexpr int kRequest = 1, kAssign = 2, kDone = 3;
}

bool mpiCompiledIn() { return true; }

Ranks startRanks() {
  Ranks r;
  if (!std::getenv("OMPI_COMM_WORLD_SIZE") && !std::getenv("PMI_SIZE")) return r;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_MULTIPLE, &provided);
  r.mpi = true;
  r.threaded = provided >= MPI_THREAD_MULTIPLE;
  MPI_Comm_rank(MPI_COMM_WORLD, &r.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &r.size);
  MPI_Comm local;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, r.rank, MPI_INFO_NULL, &local);
  MPI_Comm_size(local, &r.localSize);
  MPI_Comm_free(&local);
  return r;
}

void finishRanks(const Ranks& r, bool failed) {
  if (!r.mpi) return;
  if (failed) MPI_Abort(MPI_COMM_WORLD, 1);
  MPI_Finalize();
}

void barrier(const Ranks& r) {
  if (r.mpi) MPI_Barrier(MPI_COMM_WORLD);
}

std::vector<std::string> gatherOnRankZero(const Ranks& r, const std::string& mine) {
  if (!r.mpi) return {mine};
  const int length = int(mine.size());
  std::vector<int> lengths(size_t(r.size)), offsets(size_t(r.size));
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::string all;
  if (r.rank == 0) {
    int at = 0;
    for (int i = 0; i < r.size; ++i) offsets[size_t(i)] = at, at += lengths[size_t(i)];
    all.resize(size_t(at));
  }
  MPI_Gatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> out;
  if (r.rank == 0)
    for (int i = 0; i < r.size; ++i) out.push_back(all.substr(size_t(offsets[size_t(i)]), size_t(lengths[size_t(i)])));
  return out;
}

uint64_t sumOverRanks(const Ranks& r, uint64_t mine) {
  if (!r.mpi) return mine;
  unsigned long long in = mine, out = 0;
  MPI_Allreduce(&in, &out, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  return uint64_t(out);
}

void FrameSource::serve(bool block) {
  for (;;) {
    int flag = 0;
    MPI_Status status;
    if (block)
      MPI_Probe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &status), flag = 1;
    else
      MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
    if (!flag) return;
    long long value = 0;
    MPI_Recv(&value, 1, MPI_LONG_LONG, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (status.MPI_TAG == kDone) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++finishedAll_;
      ++reportsSeen_;
    } else if (status.MPI_TAG == kRequest) {
      long long answer = -1;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (position_ < frames_.size()) {
          answer = (long long)frames_[position_++];
          ++reportsExpected_;  // that rank reports it when done
        } else {
          ++released_;
        }
      }
      MPI_Send(&answer, 1, MPI_LONG_LONG, status.MPI_SOURCE, kAssign, MPI_COMM_WORLD);
    }
    block = false;  // after one blocking message, take what else is waiting
  }
}

std::optional<size_t> FrameSource::next() {
  if (!ranks_.mpi || ranks_.size == 1 || !dynamic_) {
    if (ranks_.mpi && ranks_.rank == 0) serve(false);
    while (position_ < frames_.size() && int(position_ % size_t(ranks_.size)) != ranks_.rank) ++position_;
    if (position_ >= frames_.size()) return std::nullopt;
    return frames_[position_++];
  }
  if (ranks_.rank == 0) {
    if (!dispatcher_.joinable()) serve(false);
    std::lock_guard<std::mutex> lock(mutex_);
    if (position_ >= frames_.size()) return std::nullopt;
    return frames_[position_++];
  }
  long long request = 0, answer = -1;
  if (!requested_) MPI_Send(&request, 1, MPI_LONG_LONG, 0, kRequest, MPI_COMM_WORLD);
  MPI_Recv(&answer, 1, MPI_LONG_LONG, 0, kAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  requested_ = false;
  if (answer < 0) return std::nullopt;
  // Ask for the next one now: the answer waits while this one renders.
  MPI_Send(&request, 1, MPI_LONG_LONG, 0, kRequest, MPI_COMM_WORLD);
  requested_ = true;
  return size_t(answer);
}

void FrameSource::finished(size_t frame) {
  if (!ranks_.mpi || ranks_.rank == 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++finishedAll_;
    return;
  }
  long long value = (long long)frame;
  MPI_Send(&value, 1, MPI_LONG_LONG, 0, kDone, MPI_COMM_WORLD);
}

size_t FrameSource::finishedAll() {
  if (ranks_.mpi && ranks_.rank == 0 && !dispatcher_.joinable()) serve(false);
  std::lock_guard<std::mutex> lock(mutex_);
  return finishedAll_;
}

bool FrameSource::allDone() {
  std::lock_guard<std::mutex> lock(mutex_);
  return released_ >= ranks_.size - 1 && reportsSeen_ >= reportsExpected_;
}

void FrameSource::drain(const std::function<void(size_t)>& progress) {
  if (!ranks_.mpi || ranks_.rank != 0 || ranks_.size == 1) return;
  if (!dynamic_) {
    reportsExpected_ = 0;
    for (size_t k = 0; k < frames_.size(); ++k) reportsExpected_ += k % size_t(ranks_.size) != 0;
    while (reportsSeen_ < reportsExpected_) {
      serve(true);
      if (progress) progress(finishedAll_);
    }
    return;
  }
  if (dispatcher_.joinable()) {
    while (!allDone()) {
      if (progress) progress(finishedAll());
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    dispatcher_.join();
    return;
  }
  while (!allDone()) {
    serve(true);
    if (progress) progress(finishedAll());
  }
}

#else  // without MPI: one rank of one

bool mpiCompiledIn() { return false; }
Ranks startRanks() { return Ranks{}; }
void finishRanks(const Ranks&, bool) {}
void barrier(const Ranks&) {}
std::vector<std::string> gatherOnRankZero(const Ranks&, const std::string& mine) { return {mine}; }
uint64_t sumOverRanks(const Ranks&, uint64_t mine) { return mine; }
void FrameSource::serve(bool) {}
std::optional<size_t> FrameSource::next() {
  if (position_ >= frames_.size()) return std::nullopt;
  return frames_[position_++];
}
void FrameSource::finished(size_t) { ++finishedAll_; }
size_t FrameSource::finishedAll() { return finishedAll_; }
bool FrameSource::allDone() { return true; }
void FrameSource::drain(const std::function<void(size_t)>&) {}

#endif

FrameSource::FrameSource(const Ranks& r, bool dynamic, std::vector<size_t> frames)
    : ranks_(r), dynamic_(dynamic), frames_(std::move(frames)) {
#ifdef NIMBUS_HAVE_MPI
  // Dynamic, rank 0: requests are answered on a thread of their own, so a
  // rank never waits for rank 0's frame to end (polling, so that it does
  // not spin a core as a blocking MPI wait would).
  if (ranks_.mpi && ranks_.threaded && dynamic_ && ranks_.rank == 0 && ranks_.size > 1)
    dispatcher_ = std::thread([this] {
      while (!stop_ && !allDone()) {
        int flag = 0;
        MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
        if (flag)
          serve(false);
        else
          std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    });
#endif
}

FrameSource::~FrameSource() {
  stop_ = true;  // rank 0 failed before the others were done: the job is aborted next
  if (dispatcher_.joinable()) dispatcher_.join();
}

}  // namespace nimbus::app
