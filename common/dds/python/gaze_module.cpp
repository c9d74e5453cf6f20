// The Python client: module `gaze`, a pybind11 binding of gaze::Client
// (gaze/client.hpp; README "Write an application", docs/GOALS.md "Python").
//
//   import gaze
//   head = gaze.Client()                  # gaze.Error if it cannot start (why in the message)
//   head.wait_for_controller(3.0)
//   g = head.look_at(1.0, 0.1, 0.2)
//   r = head.wait_motion_done(g, 5.0)     # r.outcome == gaze.Outcome.DONE
//   for e in head.events(timeout=0.5):    # every event, those the wait saw included
//       print(e.type, e.mine, e.text)
//
// Angles in radians, distances in metres, times in seconds, as in C++. Waits
// release the GIL and return to Python every 0.1 s (Ctrl-C works).
#include "gaze/client.hpp"

#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <optional>
#include <stdexcept>

namespace py = pybind11;

namespace {

using gaze::Client;

/// gaze.Error: the client could not start, or a goal was not sent (not every
/// std::runtime_error: pybind11's StopIteration is one).
struct ClientError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The goal options, by keyword.
gaze::GoalOptions goal_options(const Client& c, const py::object& lock, double speed, double time, double tolerance,
                               double dwell, const std::optional<bool>& saccades) {
  gaze::GoalOptions o;
  if (!lock.is_none()) {
    if (py::isinstance<py::int_>(lock)) {
      o.lock_mask = lock.cast<uint32_t>();
    } else {
      std::vector<std::string> items;
      if (py::isinstance<py::str>(lock)) items.push_back(lock.cast<std::string>());
      else items = lock.cast<std::vector<std::string>>();
      std::string why;
      o.lock_mask = c.lock_mask(items, &why);
      if (o.lock_mask == 0) throw py::value_error("lock: " + why);
    }
  }
  o.max_speed_radps = speed;
  o.movement_time_s = time;
  o.tolerance_rad = tolerance;
  o.dwell_s = dwell;
  o.saccades = !saccades ? gaze::SaccadeOption::kDefault : *saccades ? gaze::SaccadeOption::kOn : gaze::SaccadeOption::kOff;
  return o;
}

/// A goal's sequence number, or gaze.Error when it was not sent.
uint64_t sent(const Client& c, uint64_t seq) {
  if (seq == 0) throw ClientError("goal not sent: " + c.error());
  return seq;
}

/// A blocking call in slices of 0.1 s without the GIL, Python's signals
/// (Ctrl-C) checked between them. `step(slice)` returns true when done.
template <class Step>
void in_slices(double timeout_s, Step step) {
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const double left = timeout_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    bool done = false;
    {
      py::gil_scoped_release release;
      done = step(std::clamp(left, 0.0, 0.1));
    }
    if (done || left <= 0.1) return;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
  }
}

Client::Result wait(Client& c, uint64_t seq, double timeout_s, bool until_done) {
  Client::Result r;
  in_slices(timeout_s, [&](double slice) {
    r = until_done ? c.wait_motion_done(seq, slice) : c.wait_accepted(seq, slice);
    return r.outcome != Client::Outcome::kTimeout || r.text == "interrupted";
  });
  return r;
}

std::optional<gaze::Event> next_event(Client& c, double timeout_s) {
  gaze::Event e;
  bool got = false;
  in_slices(timeout_s, [&](double slice) { return got = c.next_event(e, slice); });
  if (!got) return std::nullopt;
  return e;
}

/// Deletes a Client without the GIL: its DDS listener threads may be in the
/// log callback, waiting for the GIL, while the participant is deleted (the
/// callbacks are pybind11 function wrappers, which take the GIL to go).
struct DeleteWithoutGil {
  void operator()(Client* c) const {
    py::gil_scoped_release release;
    delete c;
  }
};
using ClientHolder = std::unique_ptr<Client, DeleteWithoutGil>;

/// `for e in head.events(timeout)`: ends after timeout_s without an event.
struct EventIterator {
  Client* client;
  double timeout_s;
};

/// The value types: Outcome, Result, Event, Status, the event iterator.
void bind_types(py::module_& m) {
  py::enum_<Client::Outcome>(m, "Outcome")
      .value("ACCEPTED", Client::Outcome::kAccepted)
      .value("DONE", Client::Outcome::kDone)
      .value("REJECTED", Client::Outcome::kRejected)
      .value("PREEMPTED", Client::Outcome::kPreempted)
      .value("TIMEOUT", Client::Outcome::kTimeout)
      .value("ERROR", Client::Outcome::kError);

  py::class_<Client::Result>(m, "Result")
      .def_readonly("outcome", &Client::Result::outcome)
      .def_property_readonly("reason", [](const Client::Result& r) { return std::string(gaze::to_string(r.reason)); })
      .def_readonly("text", &Client::Result::text)
      .def_readonly("error_rad", &Client::Result::error_rad)
      .def("__bool__", [](const Client::Result& r) {
        return r.outcome == Client::Outcome::kDone || r.outcome == Client::Outcome::kAccepted;
      })
      .def("__repr__", [](const Client::Result& r) {
        return std::string("Result(") + gaze::to_string(r.outcome) + ", '" + r.text + "')";
      });

  py::class_<gaze::Event>(m, "Event")
      .def_property_readonly("type", [](const gaze::Event& e) { return std::string(e.type_name()); })
      .def_readonly("stamp_ns", &gaze::Event::stamp_ns)
      .def_readonly("event_seq", &gaze::Event::event_seq)
      .def_readonly("controller_id", &gaze::Event::controller_id)
      .def_readonly("client_id", &gaze::Event::client_id)
      .def_readonly("goal_seq", &gaze::Event::goal_seq)
      .def_property_readonly("mode", [](const gaze::Event& e) { return std::string(gaze::to_string(e.mode)); })
      .def_property_readonly("reason", [](const gaze::Event& e) { return std::string(gaze::to_string(e.reason)); })
      .def_readonly("text", &gaze::Event::text)
      .def_readonly("error_rad", &gaze::Event::error_rad)
      .def_readonly("target_id", &gaze::Event::target_id)
      .def_readonly("mine", &gaze::Event::mine)
      .def("__repr__", [](const gaze::Event& e) {
        return std::string("Event(") + e.type_name() + ", client " + std::to_string(e.client_id) + ", goal " +
               std::to_string(e.goal_seq) + (e.mine ? ", mine" : "") + ", '" + e.text + "')";
      });

  py::class_<gaze::Status>(m, "Status")
      .def_readonly("stamp_ns", &gaze::Status::stamp_ns)
      .def_readonly("cycle", &gaze::Status::cycle)
      .def_readonly("controller_id", &gaze::Status::controller_id)
      .def_readonly("text", &gaze::Status::text)
      .def_readonly("goal_client_id", &gaze::Status::goal_client_id)
      .def_readonly("goal_seq", &gaze::Status::goal_seq)
      .def_property_readonly("goal_mode", [](const gaze::Status& s) { return std::string(gaze::to_string(s.goal_mode)); })
      .def_property_readonly("goal_state", [](const gaze::Status& s) { return std::string(gaze::to_string(s.goal_state)); })
      .def_readonly("goal_is_mine", &gaze::Status::goal_is_mine)
      .def_readonly("goal_error_rad", &gaze::Status::goal_error_rad)
      .def_readonly("tracked_target_id", &gaze::Status::tracked_target_id)
      .def_readonly("saccade_active", &gaze::Status::saccade_active)
      .def_readonly("fixation_point_m", &gaze::Status::fixation_point_m)
      .def_readonly("q_rad", &gaze::Status::q_rad);

  py::class_<EventIterator>(m, "EventIterator")
      .def("__iter__", [](EventIterator& it) -> EventIterator& { return it; })
      .def("__next__", [](EventIterator& it) {
        std::optional<gaze::Event> e = next_event(*it.client, it.timeout_s);
        if (!e) throw py::stop_iteration();
        return *e;
      });
}

/// Client(...) with the ClientOptions as keywords.
void bind_client_init(py::class_<Client, ClientHolder>& cls) {
  cls
      .def(py::init([](const std::optional<std::string>& config, const std::optional<std::string>& model,
                       std::optional<int> domain, const std::optional<std::string>& robot_id, uint32_t client_id,
                       const std::optional<std::function<void(std::string, std::string)>>& log, const std::string& log_level) {
             gaze::ClientOptions o;
             o.config_path = config.value_or("");
             o.model = model.value_or("");
             o.domain_id = domain.value_or(-1);
             o.robot_id = robot_id.value_or("");
             o.client_id = client_id;
             static const char* kLevels[] = {"debug", "info", "warn", "error"};
             const auto* lv = std::find(std::begin(kLevels), std::end(kLevels), log_level);
             if (lv == std::end(kLevels)) throw py::value_error("log_level: expected debug, info, warn or error, got " + log_level);
             o.log_level = static_cast<gaze::LogLevel>(lv - std::begin(kLevels));
             if (log) {
               auto fn = *log;
               o.log = [fn](gaze::LogLevel level, const std::string& line) {
                 py::gil_scoped_acquire gil;
                 fn(kLevels[static_cast<int>(level)], line);
               };
             }
             ClientHolder c(new Client(o));
             if (!c->ok()) throw ClientError(c->error());
             return c;
           }),
           py::arg("config") = py::none(), py::arg("model") = py::none(), py::arg("domain") = py::none(),
           py::arg("robot_id") = py::none(), py::arg("client_id") = 0, py::arg("log") = py::none(),
           py::arg("log_level") = "info",
           "Finds the configuration ($GAZE_CONFIG, the installed share/gaze, ...), checks CYCLONEDDS_URI, joins "
           "the DDS domain ($GAZE_DDS_DOMAIN or the configuration's). gaze.Error if it cannot.");
}

/// The goals.
void bind_goals(py::class_<Client, ClientHolder>& cls) {
  cls.def("look_at",
           [](Client& c, double x, double y, double z, const std::string& frame, const py::object& lock, double speed,
              double time, double tolerance, double dwell, std::optional<bool> saccades) {
             if (frame != "base" && frame != "world") throw py::value_error("frame: expected 'base' or 'world', got '" + frame + "'");
             return sent(c, c.look_at(Eigen::Vector3d(x, y, z), goal_options(c, lock, speed, time, tolerance, dwell, saccades),
                                      frame == "world" ? gaze::GoalFrame::kWorld : gaze::GoalFrame::kHeadBase));
           },
           py::arg("x"), py::arg("y"), py::arg("z"), py::kw_only(), py::arg("frame") = "base", py::arg("lock") = py::none(),
           py::arg("speed") = 0.0, py::arg("time") = 0.0, py::arg("tolerance") = 0.0, py::arg("dwell") = 0.0,
           py::arg("saccades") = py::none(), "look at the point (x, y, z) [m], head base frame; returns the goal's seq")
      .def("look_at_angles",
           [](Client& c, double pan, double tilt, bool relative, const py::object& lock, double speed, double time,
              double tolerance, double dwell, std::optional<bool> saccades) {
             return sent(c, c.look_at_angles(pan, tilt, relative, goal_options(c, lock, speed, time, tolerance, dwell, saccades)));
           },
           py::arg("pan"), py::arg("tilt"), py::arg("relative") = false, py::kw_only(), py::arg("lock") = py::none(),
           py::arg("speed") = 0.0, py::arg("time") = 0.0, py::arg("tolerance") = 0.0, py::arg("dwell") = 0.0,
           py::arg("saccades") = py::none(), "point the camera axis at pan, tilt [rad]")
      .def("look_at_pixel",
           [](Client& cl, double u, double v, double depth, const py::object& lock, double speed, double time,
              double tolerance, double dwell, std::optional<bool> saccades) {
             return sent(cl, cl.look_at_pixel(u, v, depth, goal_options(cl, lock, speed, time, tolerance, dwell, saccades)));
           },
           py::arg("u"), py::arg("v"), py::arg("depth"), py::kw_only(), py::arg("lock") = py::none(),
           py::arg("speed") = 0.0, py::arg("time") = 0.0, py::arg("tolerance") = 0.0, py::arg("dwell") = 0.0,
           py::arg("saccades") = py::none(), "look at what the camera sees at pixel (u, v) [px] at depth [m]")
      .def("look_at_stereo_pixels",
           [](Client& cl, double ul, double vl, double ur, double vr, const py::object& lock, double speed, double time,
              double tolerance, double dwell, std::optional<bool> saccades) {
             return sent(cl, cl.look_at_stereo_pixels(ul, vl, ur, vr,
                                                      goal_options(cl, lock, speed, time, tolerance, dwell, saccades)));
           },
           py::arg("ul"), py::arg("vl"), py::arg("ur"), py::arg("vr"), py::kw_only(), py::arg("lock") = py::none(),
           py::arg("speed") = 0.0, py::arg("time") = 0.0, py::arg("tolerance") = 0.0, py::arg("dwell") = 0.0,
           py::arg("saccades") = py::none(), "look at a rectified stereo pixel pair [px] (depth from the disparity)")
      .def("track",
           [](Client& c, uint32_t target, const py::object& lock, double speed, double tolerance, std::optional<bool> saccades) {
             return sent(c, c.track(target, goal_options(c, lock, speed, 0.0, tolerance, 0.0, saccades)));
           },
           py::arg("target") = 0, py::kw_only(), py::arg("lock") = py::none(), py::arg("speed") = 0.0,
           py::arg("tolerance") = 0.0, py::arg("saccades") = py::none(), "track target N as vision reports it")
      .def("hold", [](Client& c, const py::object& lock) { return sent(c, c.hold(goal_options(c, lock, 0, 0, 0, 0, {}))); },
           py::kw_only(), py::arg("lock") = py::none(), "keep the current fixation point")
      .def("home",
           [](Client& c, const py::object& lock, double tolerance) {
             return sent(c, c.home(goal_options(c, lock, 0, 0, tolerance, 0, {})));
           },
           py::kw_only(), py::arg("lock") = py::none(), py::arg("tolerance") = 0.0, "the comfortable posture, straight ahead")
      .def("relax", [](Client& c) { return sent(c, c.relax()); }, "zero command: the head stays where it is");
}

/// Identity, waits, status and events.
void bind_waits(py::class_<Client, ClientHolder>& cls) {
  cls.def_property_readonly("client_id", &Client::client_id)
      .def_property_readonly("config_path", &Client::config_path)
      .def_property_readonly("domain", &Client::domain_id)
      .def_property_readonly("robot_id", &Client::robot_id)
      .def_property_readonly("joint_names", &Client::joint_names)
      .def("wait_for_controller", [](Client& cl, double timeout_s) {
             bool found = false;
             in_slices(timeout_s, [&](double slice) { return found = cl.wait_for_controller(slice); });
             return found;
           }, py::arg("timeout") = 3.0)
      .def("wait_accepted", [](Client& c, uint64_t seq, double t) { return wait(c, seq, t, false); }, py::arg("goal"),
           py::arg("timeout") = 3.0)
      .def("wait_motion_done", [](Client& c, uint64_t seq, double t) { return wait(c, seq, t, true); }, py::arg("goal"),
           py::arg("timeout") = 10.0, "MOTION_DONE, or the rejection, preemption or timeout; takes no event from the queue")
      .def("status",
           [](Client& c, double timeout_s) -> std::optional<gaze::Status> {
             gaze::Status s;
             bool got = false;
             {
               py::gil_scoped_release release;
               got = c.status(s, timeout_s);
             }
             if (!got) return std::nullopt;
             return s;
           },
           py::arg("timeout") = 1.0, "the newest controller status, None if none within timeout")
      .def("next_event", &next_event, py::arg("timeout") = 0.0, "the next event or None")
      .def("events", [](Client& c, double timeout_s) { return EventIterator{&c, timeout_s}; }, py::arg("timeout") = 0.5,
           py::keep_alive<0, 1>(), "iterator over the events; ends after `timeout` s without one")
      .def("on_event", [](Client& c, const std::optional<std::function<void(gaze::Event)>>& cb) {
             if (!cb) {
               c.on_event(nullptr);
               return;
             }
             auto fn = *cb;
             c.on_event([fn](const gaze::Event& e) { fn(e); });
           }, py::arg("callback"), "events to callback(event) (during the client's waits and poll), None: back to the queue")
      .def("poll", [](Client& c, double timeout_s) { return c.poll(timeout_s); }, py::arg("timeout") = 0.0)
      .def_property_readonly("queued_events", &Client::queued_events)
      .def_property_readonly("dropped_events", &Client::dropped_events)
      .def("interrupt", &Client::interrupt);
}

}  // namespace

PYBIND11_MODULE(gaze, m) {
  m.doc() = "The gaze controller's Python client (gaze::Client): goals and events over Cyclone DDS";
  py::register_exception<ClientError>(m, "Error");
  bind_types(m);
  py::class_<Client, ClientHolder> cls(m, "Client");
  bind_client_init(cls);
  bind_goals(cls);
  bind_waits(cls);
}
