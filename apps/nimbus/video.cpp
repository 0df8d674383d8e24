#include "video.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <cmath>
#include <system_error>

namespace nimbus::app {

namespace fs = std::filesystem;

namespace {

std::string averror(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

}  // namespace

struct VideoEncoder::State {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  bool ioOpen = false;

  ~State() {
    if (sws) sws_freeContext(sws);
    if (packet) av_packet_free(&packet);
    if (frame) av_frame_free(&frame);
    if (codec) avcodec_free_context(&codec);
    if (format) {
      if (ioOpen) avio_closep(&format->pb);
      avformat_free_context(format);
    }
  }

  // Sends a frame (nullptr: flush) and writes every packet the encoder has ready.
  Status encode(AVFrame* f, const std::string& file) {
    int r = avcodec_send_frame(codec, f);
    if (r < 0) return Error(file, "", "the video encoder refused a frame: " + averror(r));
    while (true) {
      r = avcodec_receive_packet(codec, packet);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return Ok{};
      if (r < 0) return Error(file, "", "video encoding failed: " + averror(r));
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      r = av_interleaved_write_frame(format, packet);  // takes the packet's data
      if (r < 0) return Error(file, "", "cannot write the video: " + averror(r));
    }
  }
};

bool videoFormatKnown(const fs::path& file) { return av_guess_format(nullptr, file.string().c_str(), nullptr) != nullptr; }

Result<std::unique_ptr<VideoEncoder>> VideoEncoder::open(const fs::path& file, int width, int height, double fps) {
  const std::string name = file.string();
  if (width < 2 || height < 2 || width % 2 || height % 2)
    return Error(name, "", "a video needs an even width and height (yuv420p), not " + std::to_string(width) + "x" +
                               std::to_string(height));
  if (!(fps > 0.0) || !std::isfinite(fps)) return Error(name, "", "the frame rate must be positive");
  const AVOutputFormat* container = av_guess_format(nullptr, name.c_str(), nullptr);
  if (!container) return Error(name, "", "no video container for the extension '" + file.extension().string() + "' (use .mp4, .mkv or .mov)");
  av_log_set_level(AV_LOG_ERROR);  // FFmpeg's and x264's chatter stays off stderr; failures come back as errors
  std::unique_ptr<VideoEncoder> v(new VideoEncoder());
  v->s_ = std::make_unique<State>();
  State& s = *v->s_;
  v->file_ = file;
  std::string hidden = ".";  // (built up in steps: GCC 12 warns falsely about "." + string)
  hidden += file.filename().string();
  hidden += ".part";
  v->temporary_ = file.parent_path() / hidden;
  v->width_ = width;
  v->height_ = height;
  const std::string temporary = v->temporary_.string();
  int r = avformat_alloc_output_context2(&s.format, container, nullptr, temporary.c_str());
  if (r < 0 || !s.format) return Error(name, "", "cannot set up the video container: " + averror(r));
  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (!codec) codec = avcodec_find_encoder(AV_CODEC_ID_H264);
  if (!codec) codec = avcodec_find_encoder(container->video_codec);
  if (!codec) return Error(name, "", "this FFmpeg has no video encoder for the container");
  v->codecName_ = codec->name;
  s.codec = avcodec_alloc_context3(codec);
  if (!s.codec) return Error(name, "", "out of memory setting up the video encoder");
  const AVRational rate = av_d2q(fps, 100000);
  s.codec->width = width;
  s.codec->height = height;
  s.codec->pix_fmt = AV_PIX_FMT_YUV420P;
  s.codec->time_base = av_inv_q(rate);
  s.codec->framerate = rate;
  s.codec->gop_size = 12;
  if (std::string(codec->name) == "libx264") {
    av_opt_set(s.codec->priv_data, "preset", "medium", 0);
    av_opt_set(s.codec->priv_data, "crf", "18", 0);  // visually lossless for renders
  } else {
    s.codec->bit_rate = int64_t(width) * height * 4;  // about 4 bits a pixel a frame at 30 fps
  }
  if (s.format->oformat->flags & AVFMT_GLOBALHEADER) s.codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  if ((r = avcodec_open2(s.codec, codec, nullptr)) < 0) return Error(name, "", "cannot open the " + v->codecName_ + " encoder: " + averror(r));
  s.stream = avformat_new_stream(s.format, nullptr);
  if (!s.stream) return Error(name, "", "cannot add a video stream");
  s.stream->time_base = s.codec->time_base;
  s.stream->avg_frame_rate = rate;
  if ((r = avcodec_parameters_from_context(s.stream->codecpar, s.codec)) < 0)
    return Error(name, "", "cannot set the stream's parameters: " + averror(r));
  if ((r = avio_open(&s.format->pb, temporary.c_str(), AVIO_FLAG_WRITE)) < 0)
    return Error(name, "", "cannot write " + temporary + ": " + averror(r));
  s.ioOpen = true;
  if ((r = avformat_write_header(s.format, nullptr)) < 0) return Error(name, "", "cannot write the video header: " + averror(r));
  s.frame = av_frame_alloc();
  s.packet = av_packet_alloc();
  if (!s.frame || !s.packet) return Error(name, "", "out of memory setting up the video encoder");
  s.frame->format = s.codec->pix_fmt;
  s.frame->width = width;
  s.frame->height = height;
  if ((r = av_frame_get_buffer(s.frame, 0)) < 0) return Error(name, "", "cannot allocate a video frame: " + averror(r));
  s.sws = sws_getContext(width, height, AV_PIX_FMT_RGB24, width, height, AV_PIX_FMT_YUV420P, SWS_BICUBIC, nullptr, nullptr, nullptr);
  if (!s.sws) return Error(name, "", "cannot set up the colour conversion");
  // BT.709 for HD video, limited range, as players expect of yuv420p.
  sws_setColorspaceDetails(s.sws, sws_getCoefficients(SWS_CS_DEFAULT), 1, sws_getCoefficients(SWS_CS_ITU709), 0, 0,
                           1 << 16, 1 << 16);
  return v;
}

VideoEncoder::~VideoEncoder() {
  if (!finished_ && !temporary_.empty()) {
    s_.reset();  // closes the file
    std::error_code ec;
    fs::remove(temporary_, ec);
  }
}

Status VideoEncoder::add(const std::vector<uint8_t>& rgb) {
  const std::string name = file_.string();
  if (rgb.size() != size_t(width_) * size_t(height_) * 3) return Error(name, "", "a frame of the wrong size");
  State& s = *s_;
  int r = av_frame_make_writable(s.frame);
  if (r < 0) return Error(name, "", "cannot reuse the video frame: " + averror(r));
  const uint8_t* src[1] = {rgb.data()};
  const int stride[1] = {3 * width_};
  sws_scale(s.sws, src, stride, 0, height_, s.frame->data, s.frame->linesize);
  s.frame->pts = pts_++;
  return s.encode(s.frame, name);
}

Status VideoEncoder::finish() {
  const std::string name = file_.string();
  State& s = *s_;
  if (Status flushed = s.encode(nullptr, name); !flushed) return flushed;
  int r = av_write_trailer(s.format);
  if (r < 0) return Error(name, "", "cannot finish the video: " + averror(r));
  r = avio_closep(&s.format->pb);
  s.ioOpen = false;
  if (r < 0) return Error(name, "", "cannot close the video: " + averror(r));
  std::error_code ec;
  fs::rename(temporary_, file_, ec);
  if (ec) return Error(name, "", "cannot move the video into place: " + ec.message());
  finished_ = true;
  return Ok{};
}

}  // namespace nimbus::app
