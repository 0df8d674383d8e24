// Video files from rendered frames, through FFmpeg's libavformat and
// libavcodec: H.264 (libx264, CRF 18, yuv420p) where the build of FFmpeg has
// it, else the container's default codec. The file is written under a
// temporary name beside the target and renamed when the trailer is written,
// so a failed or interrupted encode leaves no half-written video (and the
// rendered frames, written as images, are never at stake).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/result.h"

namespace nimbus::app {

class VideoEncoder {
 public:
  // The container from the file's extension (.mp4, .mkv, .mov, ...); the
  // frame rate in frames per second; width and height even (yuv420p).
  static Result<std::unique_ptr<VideoEncoder>> open(const std::filesystem::path& file, int width, int height, double fps);
  ~VideoEncoder();
  VideoEncoder(const VideoEncoder&) = delete;
  VideoEncoder& operator=(const VideoEncoder&) = delete;

  // One frame of tone-mapped 8-bit RGB (3 bytes per pixel, row 0 at the top).
  Status add(const std::vector<uint8_t>& rgb);
  // Flushes the encoder, writes the trailer and moves the file into place.
  Status finish();

  const std::string& codecName() const { return codecName_; }
  int64_t frames() const { return pts_; }

 private:
  VideoEncoder() = default;
  struct State;
  std::unique_ptr<State> s_;
  std::filesystem::path file_, temporary_;
  std::string codecName_;
  int width_ = 0, height_ = 0;
  int64_t pts_ = 0;
  bool finished_ = false;
};

// True when FFmpeg knows a container for the file name's extension.
bool videoFormatKnown(const std::filesystem::path& file);

}  // namespace nimbus::app
