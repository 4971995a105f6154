// SPDX-License-Identifier: BSD-3-Clause
// The source itself: one camera's session (the libusb context and the claimed device,
// each with one owner), its control channel and depth stream, and the reopen after an
// unplug with back-off. The pieces: discovery.hpp, control_channel.hpp, iso_stream.hpp.
#include "sqpose/hal/kinect_depth_source.hpp"

#include <atomic>
#include <optional>

#include "control_channel.hpp"
#include "discovery.hpp"
#include "iso_stream.hpp"
#include "sqpose/hal/backoff.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/depth_frame_ring.hpp"
#include "usb.hpp"

namespace sqpose::hal {

struct KinectDepthSource::Impl {
  Impl(Options o, const Clock& c)
      : options(o),
        clock(c),
        calibration(kinect::fallback_calibration()),
        ring(capacity::kDepthWidth, capacity::kDepthHeight),
        stream(c, ring, state),
        reopen(o.reopen_backoff_min_ns, o.reopen_backoff_max_ns) {}
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() { close_device(); }

  Options options;
  const Clock& clock;
  usb::Context context;  // first in, last out: outlives the device and the transfers
  std::optional<usb::ClaimedInterface> device;
  int iso_packet_size = kinect::kIsoPacketSize;
  DepthCalibration calibration;
  std::atomic<SourceState> state{SourceState::stopped};
  DepthFrameRing ring;
  kinect::ControlChannel control;
  kinect::IsoStream stream;
  bool want_streaming = false;
  Backoff reopen;

  /// Finds, opens and claims the camera and reads its calibration (if not open already).
  Status open() noexcept {
    if (device) return Status();
    if (!context) {
      auto c = usb::make_context();
      if (!c) return c.error();
      context = std::move(*c);
    }
    auto found = kinect::find_camera(context.get(), options.serial);
    if (!found) return found.error();
    iso_packet_size = found->iso_packet_size;
    auto claimed = kinect::claim_camera(std::move(found->handle));
    if (!claimed) return claimed.error();
    device.emplace(std::move(*claimed));
    stream.clear_lost();
    control.begin_session(device->get());
    if (options.read_calibration) {
      const Status s = control.read_calibration(calibration);
      if (!s.ok()) {
        control.end_session();
        device.reset();
        return s;
      }
    }
    return Status();
  }

  /// Starts the transfers, then the depth stream (if not running already).
  Status start_stream() noexcept {
    if (stream.running()) return Status();
    Status s = stream.start(context.get(), device->get(), iso_packet_size);
    if (s.ok()) s = control.write_registers(kinect::kDepthStartSequence);
    if (!s.ok()) {
      stop_stream();
      return s;
    }
    state = SourceState::streaming;
    return Status();
  }

  void stop_stream() noexcept {
    stream.stop_resubmitting();
    // A camera that did not answer the last command is not asked to stop: it would only
    // add another round of timeouts.
    if (device && !stream.lost() && !control.unresponsive()) {
      for (const kinect::RegisterWrite& w : kinect::kDepthStopSequence) {
        (void)control.write_register(w.reg, w.value);
      }
    }
    stream.stop();
  }

  void close_device() noexcept {
    stop_stream();
    control.end_session();
    device.reset();
  }

  Result<DepthFrame> try_reopen() noexcept {
    const MonoNs now = clock.now_ns();
    if (!reopen.due(now)) return unexpected(Errc::no_device, "Kinect unplugged");
    close_device();
    ring.reset();
    Status s = open();
    if (s.ok()) s = start_stream();
    if (!s.ok()) {
      close_device();
      (void)reopen.fail(now);
      state = SourceState::disconnected;
      return unexpected(Errc::no_device, "Kinect unplugged; reopen failed");
    }
    reopen.reset();
    return unexpected(Errc::timeout, "Kinect reopened; waiting for frames");
  }
};

KinectDepthSource::KinectDepthSource(Options options, const Clock& clock)
    : impl_(std::make_unique<Impl>(options, clock)) {}

KinectDepthSource::~KinectDepthSource() = default;

Status KinectDepthSource::open() { return impl_->open(); }

void KinectDepthSource::close() noexcept {
  impl_->close_device();
  impl_->want_streaming = false;
  impl_->state = SourceState::stopped;
}

Status KinectDepthSource::start() {
  Status s = impl_->open();
  if (s.ok()) s = impl_->start_stream();
  impl_->want_streaming = s.ok();
  return s;
}

void KinectDepthSource::stop() noexcept {
  impl_->stop_stream();
  impl_->ring.reset();
  impl_->want_streaming = false;
  impl_->state = SourceState::stopped;
}

Result<DepthFrame> KinectDepthSource::next_frame(int timeout_ms) {
  if (!impl_->want_streaming) return unexpected(Errc::unavailable, "Kinect not started");
  if (impl_->state.load() == SourceState::disconnected) {
    // Frames completed before the unplug still go out first.
    auto f = impl_->ring.try_take();
    if (f) return f;
    return impl_->try_reopen();
  }
  return impl_->ring.wait(timeout_ms);
}

void KinectDepthSource::release(const DepthFrame& frame) noexcept { impl_->ring.release(frame.slot); }

const DepthCalibration& KinectDepthSource::calibration() const noexcept { return impl_->calibration; }

DepthStats KinectDepthSource::stats() const noexcept {
  DepthStats s = impl_->stream.stats();
  s.command_retries = impl_->control.retries();
  s.frames_overwritten = impl_->ring.overwritten();
  return s;
}

SourceState KinectDepthSource::state() const noexcept { return impl_->state.load(); }

Result<std::size_t> KinectDepthSource::list(std::span<KinectInfo> out) {
  auto context = usb::make_context();
  if (!context) return unexpected(context.error());
  return kinect::list_cameras(context->get(), out);
}

}  // namespace sqpose::hal
