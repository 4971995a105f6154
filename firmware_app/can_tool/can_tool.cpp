// SPDX-License-Identifier: BSD-3-Clause
#include "can_tool.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <istream>
#include <numbers>
#include <ostream>
#include <sstream>

namespace sqpose::can_tool {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr hal::MonoNs kMs = hal::kNsPerMs;

const char* kind_name(protocol::Kind k) {
  switch (k) {
    case protocol::Kind::request: return "AC_PoseRequest";
    case protocol::Kind::alive: return "AC_Alive";
    case protocol::Kind::status: return "PM_Status";
    case protocol::Kind::position: return "PM_ObjPosition";
    case protocol::Kind::orientation: return "PM_ObjOrientation";
    case protocol::Kind::size: return "PM_ObjSize";
    case protocol::Kind::shape: return "PM_ObjShapeQuality";
  }
  return "?";
}

bool parse_uint(const std::string& s, long long lo, long long hi, long long& v) {
  int base = 10;
  std::string_view t = s;
  if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
    t.remove_prefix(2);
    base = 16;
  }
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v, base);
  return r.ec == std::errc() && r.ptr == t.data() + t.size() && v >= lo && v <= hi;
}

std::string faults_text(std::uint8_t f) {
  if (!f) return "-";
  std::string s;
  if (f & protocol::fault::depth_sensor) s += "DEPTH,";
  if (f & protocol::fault::camera) s += "CAMERA,";
  if (f & protocol::fault::controller_lost) s += "CONTROLLER_LOST,";
  if (f & protocol::fault::estop) s += "ESTOP,";
  s.pop_back();
  return s;
}

bool final_state(protocol::RequestState s) {
  using protocol::RequestState;
  return s == RequestState::busy || s == RequestState::invalid || s == RequestState::no_target ||
         s == RequestState::timeout || s == RequestState::cancelled || s == RequestState::sensor_fault ||
         s == RequestState::estop || s == RequestState::result_ready || s == RequestState::idle;
}

}  // namespace

std::string describe(const protocol::Message& m, const CanFrame& f) {
  char b[256];
  int n = std::snprintf(b, sizeof b, "%03X [", f.id);
  for (int i = 0; i < f.dlc && i < 8; ++i) n += std::snprintf(b + n, sizeof b - n, i ? " %02x" : "%02x", f.data[static_cast<std::size_t>(i)]);
  n += std::snprintf(b + n, sizeof b - n, "] %s ctr %u", kind_name(m.kind), m.counter);
  const auto& r = m.result;
  switch (m.kind) {
    case protocol::Kind::request:
      std::snprintf(b + n, sizeof b - n, " id %u %s class %u %s select %u timeout %u ms", m.request.request_id,
                    protocol::to_string(m.request.command), m.request.target_class,
                    m.request.frame == protocol::FrameSel::robot_base ? "ROBOT_BASE" : "CAMERA",
                    static_cast<unsigned>(m.request.select), m.request.timeout_ms);
      break;
    case protocol::Kind::alive:
      std::snprintf(b + n, sizeof b - n, " %s motion %d", protocol::to_string(m.alive.arm_state), m.alive.motion_enabled);
      break;
    case protocol::Kind::status:
      std::snprintf(b + n, sizeof b - n, " tag %u id %u %s module %s faults %s conf %.1f%% class %u age %u ms",
                    m.status.result_tag, m.status.request_id, protocol::to_string(m.status.state),
                    protocol::to_string(m.status.module), faults_text(m.status.faults).c_str(),
                    m.status.confidence * 0.5, m.status.object_class, m.status.age_4ms * 4u);
      break;
    case protocol::Kind::position:
      std::snprintf(b + n, sizeof b - n, " tag %u x %.2f y %.2f z %.2f mm", m.tag, r.position.x() * 1e3,
                    r.position.y() * 1e3, r.position.z() * 1e3);
      break;
    case protocol::Kind::orientation:
      std::snprintf(b + n, sizeof b - n, " tag %u roll %.2f pitch %.2f yaw %.2f deg", m.tag, r.rpy.x() * kDeg,
                    r.rpy.y() * kDeg, r.rpy.z() * kDeg);
      break;
    case protocol::Kind::size:
      std::snprintf(b + n, sizeof b - n, " tag %u a1 %.1f a2 %.1f a3 %.1f mm", m.tag, r.semi_axes.x() * 1e3,
                    r.semi_axes.y() * 1e3, r.semi_axes.z() * 1e3);
      break;
    case protocol::Kind::shape:
      std::snprintf(b + n, sizeof b - n, " tag %u e1 %.2f e2 %.2f rms %.1f mm objects %u points %u", m.tag, r.e1,
                    r.e2, r.fit_rms * 1e3, r.objects_seen, r.points_used);
      break;
  }
  return b;
}

std::string describe(const protocol::CommittedResult& c) {
  const auto& r = c.result;
  char b[320];
  std::snprintf(b, sizeof b,
                "RESULT request %u tag %u: position [%.1f %.1f %.1f] mm, rpy [%.2f %.2f %.2f] deg, semi-axes "
                "[%.1f %.1f %.1f] mm, e [%.2f %.2f], rms %.1f mm, confidence %.1f%%, class %u, %u objects seen, "
                "age %u ms",
                c.status.request_id, c.tag, r.position.x() * 1e3, r.position.y() * 1e3, r.position.z() * 1e3,
                r.rpy.x() * kDeg, r.rpy.y() * kDeg, r.rpy.z() * kDeg, r.semi_axes.x() * 1e3, r.semi_axes.y() * 1e3,
                r.semi_axes.z() * 1e3, r.e1, r.e2, r.fit_rms * 1e3, c.status.confidence * 0.5, c.status.object_class,
                r.objects_seen, c.status.age_4ms * 4u);
  return b;
}

std::string parse(const std::vector<std::string>& a, Options& o) {
  if (a.size() < 2) return "expected IFACE ACTION";
  o.interface = a[0];
  o.action = a[1];
  const std::string acts[] = {"locate", "track", "learn", "cancel", "clear-faults", "monitor"};
  bool known = false;
  for (const auto& x : acts) known = known || x == o.action;
  if (!known) return "unknown action '" + o.action + "'";
  for (std::size_t i = 2; i < a.size(); ++i) {
    if (i + 1 >= a.size()) return "missing value for " + a[i];
    const std::string& k = a[i];
    const std::string& v = a[++i];
    long long n = 0;
    if (k == "--base" && parse_uint(v, 0, kCanMaxStdId, n)) {
      o.ids.base = static_cast<std::uint16_t>(n);
      if (!o.ids.validate().ok()) return o.ids.validate().detail();
    } else if (k == "--frame" && (v == "base" || v == "camera")) {
      o.frame = v == "base" ? protocol::FrameSel::robot_base : protocol::FrameSel::camera;
    } else if (k == "--select" && (v == "nearest" || v == "largest" || v == "confident")) {
      o.select = v == "nearest" ? protocol::SelectMode::nearest
                 : v == "largest" ? protocol::SelectMode::largest : protocol::SelectMode::most_confident;
    } else if (k == "--class" && parse_uint(v, 0, 255, n)) {
      o.target_class = static_cast<std::uint8_t>(n);
    } else if (k == "--id" && parse_uint(v, 1, 255, n)) {
      o.request_id = static_cast<std::uint8_t>(n);
    } else if (k == "--timeout-ms" && parse_uint(v, 0, 65535, n)) {
      o.timeout_ms = static_cast<std::uint16_t>(n);
    } else if (k == "--listen-ms" && parse_uint(v, 1, 3'600'000, n)) {
      o.listen_ms = static_cast<int>(n);
    } else {
      return "bad option " + k + " " + v;
    }
  }
  if (o.action == "learn" && o.target_class == 0) return "learn needs --class K (1..)";
  return "";
}

int run(const Options& o, hal::CanLink& link, const hal::Clock& clock, const std::function<void()>& idle,
        std::ostream& out) {
  const hal::CanFilter filter{o.ids.id(protocol::Offset::status), protocol::kHalfBlockMask};
  if (const Status s = link.set_filters({&filter, 1}); !s.ok()) {
    out << "cannot set the receive filter: " << s.detail() << "\n";
    return 1;
  }
  protocol::TxCounters tx;
  protocol::Receiver rx(o.ids, protocol::Receiver::Side::controller);
  protocol::ResultAssembler asmb;
  const hal::MonoNs t0 = clock.now_ns();
  auto stamp = [&] {
    char b[32];
    std::snprintf(b, sizeof b, "%9.1f ms  ", static_cast<double>(clock.now_ns() - t0) * 1e-6);
    return std::string(b);
  };
  auto send = [&](const CanFrame& f, bool print) {
    const Status s = link.send(f, 10);
    if (!s.ok()) out << stamp() << "TX failed: " << s.detail() << "\n";
    if (print) out << stamp() << "TX " << describe(*protocol::decode(o.ids, f), f) << "\n";
  };
  protocol::PoseRequest req{o.request_id, protocol::Command::none, o.target_class, o.frame, o.select, o.timeout_ms};
  if (o.action == "locate") req.command = protocol::Command::locate;
  if (o.action == "track") req.command = protocol::Command::track;
  if (o.action == "learn") req.command = protocol::Command::learn;
  if (o.action == "cancel") req.command = protocol::Command::cancel;
  if (o.action == "clear-faults") req.command = protocol::Command::clear_faults;
  const bool monitor = req.command == protocol::Command::none;

  hal::MonoNs next_alive = t0, sent_at = 0;
  int sends = 0;
  bool echoed = false, ended = false, have_result = false;
  protocol::RequestState last = protocol::RequestState::idle;
  const hal::MonoNs end = t0 + o.listen_ms * kMs;
  // A first alive frame, so the PM sees a controller before the request.
  while (clock.now_ns() < end && !ended) {
    const hal::MonoNs now = clock.now_ns();
    if (now >= next_alive) {
      send(protocol::encode(o.ids, protocol::Alive{protocol::ArmState::idle, false, false}, tx.next(protocol::Offset::alive)), false);
      next_alive += protocol::kAlivePeriodMs * kMs;
    }
    if (!monitor && !echoed && sends <= protocol::kMaxRequestRetries &&
        (sends == 0 ? now - t0 >= 20 * kMs : now - sent_at >= protocol::kRequestRetryMs * kMs)) {
      send(protocol::encode(o.ids, req, tx.next(protocol::Offset::request)), true);
      sent_at = now;
      ++sends;
    }
    auto f = link.receive(1);
    if (!f) {
      if (f.error().code == Errc::no_device) {
        out << stamp() << "the CAN link is down\n";
        return 1;
      }
      if (idle) idle();
      continue;
    }
    const CanFrame& frame = *f;
    const auto acc = rx.accept(frame);
    if (!acc.ok()) {
      out << stamp() << "RX " << std::hex << frame.id << std::dec << " dropped: " << protocol::to_string(acc.reject) << "\n";
      continue;
    }
    const protocol::Message& m = acc.message;
    // Cyclic statuses of nothing new are noise in a bring-up log: print state changes.
    const bool quiet_status = m.kind == protocol::Kind::status && m.status.result_tag == 0 && echoed &&
                              m.status.request_id == req.request_id && m.status.state == last;
    if (!quiet_status) out << stamp() << "RX " << describe(m, frame) << "\n";
    protocol::CommittedResult cr;
    if (asmb.feed(m, now, cr)) {
      out << stamp() << describe(cr) << "\n";
      have_result = true;
    }
    if (m.kind == protocol::Kind::status && !monitor && m.status.request_id == req.request_id) {
      echoed = true;
      last = m.status.state;
      if (req.command != protocol::Command::track && final_state(m.status.state) &&
          (m.status.state != protocol::RequestState::result_ready || m.status.result_tag != 0 ||
           req.command == protocol::Command::cancel)) {
        ended = true;
      }
      if (req.command == protocol::Command::track && final_state(m.status.state) &&
          m.status.state != protocol::RequestState::result_ready) {
        ended = true;
      }
    }
  }
  if (monitor) return 0;
  if (!echoed) {
    out << "no answer from the PM for request " << unsigned(req.request_id) << " (sent " << sends << " times)\n";
    return 1;
  }
  out << "request " << unsigned(req.request_id) << ": " << protocol::to_string(last) << "\n";
  if (req.command == protocol::Command::cancel) return last == protocol::RequestState::cancelled ? 0 : 1;
  if (req.command == protocol::Command::clear_faults) return 0;
  return have_result ? 0 : 1;
}

int decode(std::istream& in, const protocol::MessageIds& ids, std::ostream& out) {
  protocol::Receiver rx(ids, protocol::Receiver::Side::controller);
  protocol::Receiver rx_pm(ids, protocol::Receiver::Side::module);
  protocol::ResultAssembler asmb;
  std::string line;
  int read = 0;
  std::int64_t t = 0;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string s; ls >> s;) tok.push_back(s);
    CanFrame f;
    bool ok = false;
    for (std::size_t i = 0; i < tok.size() && !ok; ++i) {
      const auto hash = tok[i].find('#');
      if (hash == std::string::npos) continue;  // candump -L / cansend: ID#HEX
      long long id = 0;
      if (!parse_uint("0x" + tok[i].substr(0, hash), 0, kCanMaxStdId, id)) break;
      const std::string hex = tok[i].substr(hash + 1);
      if (hex.size() % 2 || hex.size() > 16) break;
      f.id = static_cast<std::uint16_t>(id);
      f.dlc = static_cast<std::uint8_t>(hex.size() / 2);
      ok = true;
      for (std::size_t k = 0; k < f.dlc && ok; ++k) {
        long long b = 0;
        ok = parse_uint("0x" + hex.substr(2 * k, 2), 0, 255, b);
        f.data[k] = static_cast<std::uint8_t>(b);
      }
    }
    if (!ok) {  // candump: IFACE ID [DLC] B0 B1 ...
      for (std::size_t i = 0; i + 2 < tok.size() && !ok; ++i) {
        long long id = 0, dlc = 0;
        if (tok[i + 1].size() < 3 || tok[i + 1].front() != '[' ||
            !parse_uint(tok[i + 1].substr(1, tok[i + 1].size() - 2), 0, kCanMaxDlc, dlc) || !parse_uint("0x" + tok[i], 0, kCanMaxStdId, id)) {
          continue;
        }
        if (i + 2 + static_cast<std::size_t>(dlc) > tok.size()) break;
        f.id = static_cast<std::uint16_t>(id);
        f.dlc = static_cast<std::uint8_t>(dlc);
        ok = true;
        for (std::size_t k = 0; k < f.dlc && ok; ++k) {
          long long b = 0;
          ok = parse_uint("0x" + tok[i + 2 + k], 0, 255, b);
          f.data[k] = static_cast<std::uint8_t>(b);
        }
      }
    }
    if (!ok) continue;
    ++read;
    ++t;
    const bool from_ac = f.id >= ids.base && f.id < ids.base + 8;
    const auto acc = (from_ac ? rx_pm : rx).accept(f);
    if (!acc.ok()) {
      char b[64];
      std::snprintf(b, sizeof b, "%03X dropped: ", f.id);
      out << b << protocol::to_string(acc.reject) << "\n";
      continue;
    }
    out << describe(acc.message, f) << "\n";
    protocol::CommittedResult cr;
    if (!from_ac && asmb.feed(acc.message, t, cr)) out << describe(cr) << "\n";  // no times: all "at once"
  }
  return read > 0 ? 0 : 1;
}

}  // namespace sqpose::can_tool
