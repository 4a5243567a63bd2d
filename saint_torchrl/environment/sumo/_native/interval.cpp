// _sumocpp: one decision interval of SUMO in C++, the hot path of the "native" backend.
//
// saint_torchrl/environment/sumo/native.py drives it; python_api.py (SumoSimulation) is
// the specification: the slots, serials, gaps and collision counts written here must equal
// what SumoSimulation._run_interval writes, value for value, because the env's tests compare
// both backends bit for bit. Where a line looks odd, the comment says which Python line it
// mirrors.
//
// This links the eclipse-sumo wheel's libsumocpp, a copy of SUMO separate from the Python
// libsumo module's (that one is statically linked): one simulation per process each.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/unordered_map.h>
#include <nanobind/stl/vector.h>

#include <libsumo/Simulation.h>
#include <libsumo/TraCIDefs.h>
#include <libsumo/Vehicle.h>
#include <libsumo/VehicleType.h>

#include <algorithm>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

namespace nb = nanobind;
using libsumo::Simulation;
using libsumo::Vehicle;
using libsumo::VehicleType;

#ifndef SAINT_SUMO_VERSION
#define SAINT_SUMO_VERSION "unknown"
#endif

namespace {

// Python's math.hypot(x, y), bit for bit: CPython's vector_norm of this interpreter's version
// (compiled per Python version). libm's hypot differs from it in the last bit of ~0.6 % of
// inputs, which would break the backends' bit-for-bit equality where a gap comes from
// positions (junction_gap below). Built with -ffp-contract=off: no fused multiply-adds.
#if PY_VERSION_HEX >= 0x030C0000
double py_hypot(double a, double b) {  // 3.12+: exact products by fma (dl_mul), dl_fast_sum
    a = std::fabs(a);
    b = std::fabs(b);
    const double max = b > a ? b : a;
    if (std::isinf(max)) return max;
    if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<double>::quiet_NaN();
    if (max == 0.0) return max;
    int max_e;
    std::frexp(max, &max_e);
    if (max_e < -1023) return DBL_MIN * py_hypot(a / DBL_MIN, b / DBL_MIN);
    const double scale = std::ldexp(1.0, -max_e);
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0;
    for (double x : {a, b}) {
        x *= scale;
        const double hi = x * x, lo = std::fma(x, x, -hi);  // dl_mul
        const double sum = csum + hi, err = (csum - sum) + hi;  // dl_fast_sum
        csum = sum;
        frac1 += lo;
        frac2 += err;
    }
    double h = std::sqrt(csum - 1.0 + (frac1 + frac2));
    const double hi = -h * h, lo = std::fma(-h, h, -hi);
    const double sum = csum + hi, err = (csum - sum) + hi;
    csum = sum;
    frac1 += lo;
    frac2 += err;
    const double x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}
#else
double py_hypot(double a, double b) {  // 3.11: Veltkamp-Dekker splitting, three compensated sums
    const double T27 = 134217729.0;  // 2**27 + 1
    a = std::fabs(a);
    b = std::fabs(b);
    const double max = b > a ? b : a;
    if (std::isinf(max)) return max;
    if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<double>::quiet_NaN();
    if (max == 0.0) return max;
    int max_e;
    std::frexp(max, &max_e);
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, x, t, hi, lo, old;
    if (max_e < -1023) {  // subnormal: CPython 3.11 divides by the largest instead of scaling
        for (double v : {a, b}) {
            x = v / max;
            x = x * x;
            old = csum;
            csum += x;
            frac1 += (old - csum) + x;
        }
        return max * std::sqrt(csum - 1.0 + frac1);
    }
    const double scale = std::ldexp(1.0, -max_e);
    for (double v : {a, b}) {
        x = v * scale;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        old = csum;
        csum += x;
        frac1 += (old - csum) + x;
        x = 2.0 * hi * lo;
        old = csum;
        csum += x;
        frac2 += (old - csum) + x;
        frac3 += lo * lo;
    }
    const double h = std::sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    t = h * T27;
    hi = t - (t - h);
    lo = h - hi;
    x = -hi * hi;
    old = csum;
    csum += x;
    frac1 += (old - csum) + x;
    x = -2.0 * hi * lo;
    old = csum;
    csum += x;
    frac2 += (old - csum) + x;
    x = -lo * lo;
    old = csum;
    csum += x;
    frac3 += (old - csum) + x;
    x = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + x / (2.0 * h)) / scale;
}
#endif

// The record's arrays, written in place: no implicit conversion may copy them (noconvert below).
template <typename T, typename Dims>
using Array = nb::ndarray<T, Dims, nb::c_contig, nb::device::cpu>;
using Steps = Array<float, nb::ndim<2>>;  // [K, S]
using Roles = Array<int8_t, nb::ndim<2>>;
using Leaders = Array<int32_t, nb::ndim<2>>;  // [K, S] the leader's slot, -1 none
using Counts = Array<int64_t, nb::ndim<1>>;  // [K] or [S]
using Flags = Array<bool, nb::ndim<1>>;
using Statics = Array<float, nb::ndim<1>>;

struct VehicleClass {
    bool equipped;
    double length, sigma, min_gap;
};

struct Follower {
    int slot, leader;
    double distance;
    const std::string* id;  // the follower's and the leader's ids: keys of slot_of_, stable in the pass
    const std::string* leader_id;
};

// One collision as SumoSimulation's CollisionReport takes it: time, collider, victim, their types,
// their speeds, lane, kind.
using Collision = std::tuple<double, std::string, std::string, std::string, std::string, double, double, std::string,
                             std::string>;

// One simulation's vehicle slots and the interval loop over them (SumoSimulation's state).
class Interval {
public:
    Interval(int max_vehicles, double leader_lookahead, std::unordered_map<std::string, int> lane_roles,
             const std::vector<std::tuple<std::string, bool, double, double, double>>& classes)
        : slots_(max_vehicles), lookahead_(leader_lookahead) {
        if (max_vehicles < 1) {
            throw std::invalid_argument("max_vehicles must be >= 1");
        }
        for (const auto& [lane, role] : lane_roles) {
            roles_.emplace(lane, static_cast<int8_t>(role));
        }
        for (const auto& [name, equipped, length, sigma, min_gap] : classes) {
            classes_[name] = VehicleClass{equipped, length, sigma, min_gap};
            if (equipped) {
                equipped_types_.push_back(name);  // in the vehicle_classes order, as Simulation.equipped_types
            }
        }
        reset();
    }

    // A new episode: SumoSimulation._reset_vehicle_state, and the commanded gap forgotten.
    void reset() {
        slot_of_.clear();
        free_.resize(slots_);
        // The free list is range(S - 1, -1, -1) popped from its end, so slot 0 goes first and a
        // released slot is the next one reused (LIFO): the slots, hence every [K, S] array, equal
        // the Python backend's only if this order is the same.
        for (int i = 0; i < slots_; ++i) {
            free_[i] = slots_ - 1 - i;
        }
        leaving_.clear();
        collided_.clear();
        reports_.clear();
        next_serial_ = 0;
        used_ = 0;
        min_gap_.assign(slots_, 0.0f);
        equipped_.assign(slots_, 0);
        length_.assign(slots_, 0.0f);
        sigma_.assign(slots_, 0.0f);
        serial_.assign(slots_, -1);
        own_gap_.assign(slots_, std::numeric_limits<double>::quiet_NaN());
        id_of_.assign(slots_, std::string());
        ids_.clear();
        internal_.assign(slots_, 0);
        gap_ = std::numeric_limits<double>::quiet_NaN();
    }

    // SumoSimulation.set_equipped_gap: the equipped types' minGap, and the slots' copy of it.
    void set_equipped_gap(double gap) {
        if (gap == gap_) {
            return;
        }
        for (const std::string& type : equipped_types_) {
            VehicleType::setMinGap(type, gap);
        }
        gap_ = gap;
        const float stored = static_cast<float>(gap);  // numpy's float64 -> float32 assignment
        for (int s = 0; s < slots_; ++s) {
            if (equipped_[s] && std::isnan(own_gap_[s])) {  // a vehicle's own gap stays
                min_gap_[s] = stored;
            }
        }
    }

    // SumoSimulation.set_vehicle_gaps: each vehicle's own minGap, where it changes.
    void set_vehicle_gaps(const std::vector<int>& slots, const std::vector<double>& gaps) {
        if (slots.size() != gaps.size()) {
            throw std::invalid_argument("set_vehicle_gaps: one gap per slot");
        }
        for (size_t i = 0; i < slots.size(); ++i) {
            const int slot = slots[i];
            const double gap = gaps[i];
            if (slot < 0 || slot >= slots_) {
                throw std::invalid_argument("slot " + std::to_string(slot) + " is not a record column");
            }
            const double own = own_gap_[slot];
            if (gap == own || (std::isnan(own) && gap == gap_)) {  // already held
                continue;
            }
            if (id_of_[slot].empty() || !equipped_[slot]) {
                throw std::invalid_argument("slot " + std::to_string(slot) +
                                            " holds no equipped vehicle in the network: its gap cannot be set");
            }
            Vehicle::setMinGap(id_of_[slot], gap);
            own_gap_[slot] = gap;
            min_gap_[slot] = static_cast<float>(gap);  // numpy's float64 -> float32 assignment
        }
    }

    // SumoSimulation.present_serials: the serial in each column now, -1 where none.
    std::vector<int64_t> present_serials() const { return serial_; }

    // SumoSimulation.vehicle_id: SUMO's id of an episode serial.
    std::string vehicle_id(int64_t serial) const {
        if (serial < 0 || serial >= static_cast<int64_t>(ids_.size())) {
            throw std::out_of_range("no vehicle has serial " + std::to_string(serial) + " in this episode");
        }
        return ids_[static_cast<size_t>(serial)];
    }

    // SumoSimulation.lane_positions: (lane id, position on it) of the vehicle in each column, ("", nan) if none.
    std::vector<std::pair<std::string, double>> lane_positions(const std::vector<int>& slots) const {
        std::vector<std::pair<std::string, double>> out;
        out.reserve(slots.size());
        for (const int slot : slots) {
            if (slot < 0 || slot >= slots_) {
                throw std::invalid_argument("slot " + std::to_string(slot) + " is not a record column");
            }
            const std::string& id = id_of_[slot];
            if (id.empty()) {
                out.emplace_back(std::string(), std::numeric_limits<double>::quiet_NaN());
            } else {
                out.emplace_back(Vehicle::getLaneID(id), Vehicle::getLanePosition(id));
            }
        }
        return out;
    }

    // The collisions first seen since the last call (SumoSimulation.collision_log's entries).
    std::vector<Collision> take_collisions() {
        std::vector<Collision> out;
        out.swap(reports_);
        return out;
    }

    double equipped_gap() const { return gap_; }
    int used() const { return used_; }
    int slots() const { return slots_; }

    // SumoSimulation._run_interval: K sub-steps into the record's arrays; returns record.used.
    int run(Steps speed, Steps accel, Steps gap, Steps leader_speed, Leaders leader_slot, Roles role, Counts collisions,
            Counts arrivals, Flags equipped, Statics length, Statics sigma, Counts serial, int previous_used) {
        const size_t steps = speed.shape(0);
        const size_t slots = static_cast<size_t>(slots_);
        for (const auto* a : {&speed, &accel, &gap, &leader_speed}) {
            check_shape(a->shape(0), steps, a->shape(1), slots);
        }
        check_shape(role.shape(0), steps, role.shape(1), slots);
        check_shape(leader_slot.shape(0), steps, leader_slot.shape(1), slots);
        check_shape(collisions.shape(0), steps, arrivals.shape(0), steps);
        check_shape(equipped.shape(0), slots, length.shape(0), slots);
        check_shape(sigma.shape(0), slots, serial.shape(0), slots);
        if (previous_used < 0 || previous_used > slots_) {
            throw std::invalid_argument("record.used must be in [0, max_vehicles]");
        }
        float* sp = speed.data();
        float* ac = accel.data();
        float* gp = gap.data();
        float* ls = leader_speed.data();
        int8_t* ro = role.data();
        int32_t* ld = leader_slot.data();
        int64_t* col = collisions.data();
        int64_t* arr = arrivals.data();
        {
            nb::gil_scoped_release release;
            clear(sp, ac, gp, ls, ld, ro, col, arr, steps, slots, static_cast<size_t>(previous_used));
            std::vector<Follower> followers;
            followers.reserve(slot_of_.size());
            for (size_t k = 0; k < steps; ++k) {
                Simulation::step();
                for (const std::string& id : Simulation::getDepartedIDList()) {
                    admit(id);
                }
                const std::vector<std::string> arrived = Simulation::getArrivedIDList();
                for (const std::string& id : arrived) {  // slots are released at the interval's end
                    const auto it = slot_of_.find(id);
                    if (it == slot_of_.end()) {
                        throw std::runtime_error("vehicle '" + id + "' arrived without having departed");
                    }
                    leaving_.push_back(it->second);
                    slot_of_.erase(it);
                }
                arr[k] = static_cast<int64_t>(arrived.size());
                const std::vector<libsumo::TraCICollision> found = Simulation::getCollisions();
                if (!found.empty()) {
                    col[k] = count_new_collisions(found);
                }
                // The subscriptions of the Python backend call these same getters after the step.
                const size_t row = k * slots;
                followers.clear();
                for (const auto& [id, slot] : slot_of_) {
                    sp[row + slot] = static_cast<float>(Vehicle::getSpeed(id));
                    ac[row + slot] = static_cast<float>(Vehicle::getAcceleration(id));
                    const std::string lane_id = Vehicle::getLaneID(id);
                    const auto lane = roles_.find(lane_id);
                    ro[row + slot] = lane == roles_.end() ? int8_t(-1) : lane->second;
                    internal_[slot] = !lane_id.empty() && lane_id[0] == ':';  // a junction-internal lane
                    const std::pair<std::string, double> leader = Vehicle::getLeader(id, lookahead_);
                    if (!leader.first.empty()) {  // a leader counts only if it holds a slot
                        const auto it = slot_of_.find(leader.first);
                        if (it != slot_of_.end()) {
                            followers.push_back(Follower{slot, it->second, leader.second, &id, &it->first});
                        }
                    }
                }
                // After every speed of the sub-step is in: a leader's may come later in the loop.
                for (const Follower& f : followers) {
                    // SUMO's leader distance excludes the follower's minGap. numpy adds the float64
                    // distance and the float32 minGap in float64, then stores float32: so here.
                    gp[row + f.slot] = static_cast<float>(f.distance + static_cast<double>(min_gap_[f.slot]));
                    ls[row + f.slot] = sp[row + f.leader];
                    ld[row + f.slot] = static_cast<int32_t>(f.leader);
                    if (f.distance == 0.0 && internal_[f.leader]) {  // SumoSimulation._junction_gaps
                        gp[row + f.slot] = junction_gap(f);
                    }
                }
            }
        }
        // The statics as they stand at the interval's end, before the arrived vehicles' slots are freed.
        std::copy(equipped_.begin(), equipped_.end(), equipped.data());
        std::copy(length_.begin(), length_.end(), length.data());
        std::copy(sigma_.begin(), sigma_.end(), sigma.data());
        std::copy(serial_.begin(), serial_.end(), serial.data());
        release();
        return used_;
    }

private:
    static void check_shape(size_t a, size_t expected_a, size_t b, size_t expected_b) {
        if (a != expected_a || b != expected_b) {
            throw std::invalid_argument(
                "the record's arrays must be [K, max_vehicles] (per sub-step), [K] (per sub-step counts) "
                "or [max_vehicles] (statics), as IntervalRecord(K, max_vehicles) makes them");
        }
    }

    // IntervalRecord.clear(record.used): only the columns the last interval could have written.
    static void clear(float* sp, float* ac, float* gp, float* ls, int32_t* ld, int8_t* ro, int64_t* col, int64_t* arr,
                      size_t steps, size_t slots, size_t used) {
        const float nan = std::numeric_limits<float>::quiet_NaN();
        const float inf = std::numeric_limits<float>::infinity();
        for (size_t k = 0; k < steps; ++k) {
            const size_t row = k * slots;
            std::fill_n(sp + row, used, nan);
            std::fill_n(ac + row, used, nan);
            std::fill_n(gp + row, used, inf);
            std::fill_n(ls + row, used, nan);
            std::fill_n(ld + row, used, int32_t(-1));
            std::fill_n(ro + row, used, int8_t(-1));
            col[k] = 0;
            arr[k] = 0;
        }
    }

    // libsumo reports the distance to a leader whose front is on a junction-internal lane as 0,
    // however far it is: there the gap is front bumper to front bumper less the leader's length,
    // max(math.hypot(lx - fx, ly - fy) - length, 0.0) in Python, stored float32.
    float junction_gap(const Follower& f) const {
        const libsumo::TraCIPosition follower = Vehicle::getPosition(*f.id);
        const libsumo::TraCIPosition leader = Vehicle::getPosition(*f.leader_id);
        const double gap = py_hypot(leader.x - follower.x, leader.y - follower.y) - static_cast<double>(length_[f.leader]);
        return static_cast<float>(0.0 > gap ? 0.0 : gap);  // Python's max(gap, 0.0)
    }

    // SumoSimulation._admit: the next free slot, the vehicle's statics, its minGap, a serial.
    void admit(const std::string& id) {
        if (free_.empty()) {
            throw std::overflow_error("max_vehicles");  // native.py words the SumoError
        }
        const int slot = free_.back();
        free_.pop_back();
        used_ = std::max(used_, slot + 1);
        slot_of_[id] = slot;
        VehicleClass cls;
        const auto known = classes_.find(Vehicle::getTypeID(id));
        if (known != classes_.end()) {
            cls = known->second;
        } else {  // a type this package did not write: read it once
            const double length = Vehicle::getLength(id);
            cls = VehicleClass{false, length, 0.0, Vehicle::getMinGap(id)};
        }
        equipped_[slot] = cls.equipped;
        length_[slot] = static_cast<float>(cls.length);
        sigma_[slot] = static_cast<float>(cls.sigma);
        if (cls.equipped && !std::isnan(gap_)) {  // a gap was commanded since the start
            min_gap_[slot] = static_cast<float>(gap_);
        } else {
            min_gap_[slot] = static_cast<float>(cls.equipped ? Vehicle::getMinGap(id) : cls.min_gap);
        }
        serial_[slot] = next_serial_++;
        id_of_[slot] = id;
        ids_.push_back(id);
    }

    // SumoSimulation._release: the interval's arrivals' slots back on the free list, in arrival order.
    void release() {
        for (const int slot : leaving_) {
            serial_[slot] = -1;
            equipped_[slot] = 0;
            own_gap_[slot] = std::numeric_limits<double>::quiet_NaN();
            id_of_[slot].clear();
            free_.push_back(slot);
        }
        leaving_.clear();
    }

    // --collision.action warn re-reports an overlap every step: count each (collider, victim) once.
    int64_t count_new_collisions(const std::vector<libsumo::TraCICollision>& found) {
        int64_t fresh = 0;
        for (const libsumo::TraCICollision& c : found) {
            if (collided_.emplace(c.collider, c.victim).second) {
                ++fresh;
                reports_.emplace_back(Simulation::getTime(), c.collider, c.victim, c.colliderType, c.victimType,
                                      c.colliderSpeed, c.victimSpeed, c.lane, c.type);
            }
        }
        return fresh;
    }

    int slots_;
    double lookahead_;
    std::unordered_map<std::string, int8_t> roles_;
    std::unordered_map<std::string, VehicleClass> classes_;
    std::vector<std::string> equipped_types_;
    std::unordered_map<std::string, int> slot_of_;
    std::vector<int> free_;
    std::vector<int> leaving_;
    std::set<std::pair<std::string, std::string>> collided_;
    std::vector<Collision> reports_;
    int64_t next_serial_ = 0;
    int used_ = 0;
    std::vector<float> min_gap_;
    std::vector<uint8_t> equipped_;  // not vector<bool>: copied out bytewise into numpy's bool
    std::vector<float> length_;
    std::vector<float> sigma_;
    std::vector<int64_t> serial_;
    std::vector<double> own_gap_;  // per slot, the vehicle's own commanded gap (NaN: its type's)
    std::vector<std::string> id_of_;  // per slot, the SUMO id of its vehicle ("" when free)
    std::vector<std::string> ids_;  // per serial, the SUMO id, for the episode
    std::vector<uint8_t> internal_;  // per slot, this sub-step: on a junction-internal lane
    double gap_;
};

}  // namespace

void bind_measures(nb::module_& m);  // measures.cpp: the per-sub-step work of TrafficMeter.measure
// reference_loop.cpp: the benchmarks' bare loop, a free function of this module that no backend calls
void bind_reference_loop(nb::module_& m);

NB_MODULE(_sumocpp, m) {
    m.doc() = "One decision interval of SUMO in C++ (libsumocpp), for saint_torchrl's native backend.";
    m.attr("SUMO_VERSION") = SAINT_SUMO_VERSION;  // the eclipse-sumo release this was compiled against
    // An env still referenced when the interpreter exits (a notebook, a failed doctest) is not
    // a leak worth a page of warnings: its simulation is closed by the OS with the process.
    nb::set_leak_warnings(false);

    nb::class_<Interval>(m, "Interval")
        .def(nb::init<int, double, std::unordered_map<std::string, int>,
                      const std::vector<std::tuple<std::string, bool, double, double, double>>&>(),
             nb::arg("max_vehicles"), nb::arg("leader_lookahead"), nb::arg("lane_roles"), nb::arg("classes"))
        .def("reset", &Interval::reset)
        .def("set_equipped_gap", &Interval::set_equipped_gap, nb::arg("gap"))
        .def("take_collisions", &Interval::take_collisions)
        .def("set_vehicle_gaps", &Interval::set_vehicle_gaps, nb::arg("slots"), nb::arg("gaps"))
        .def("present_serials", &Interval::present_serials)
        .def("vehicle_id", &Interval::vehicle_id, nb::arg("serial"))
        .def("lane_positions", &Interval::lane_positions, nb::arg("slots"))
        .def_prop_ro("equipped_gap", &Interval::equipped_gap)
        .def_prop_ro("used", &Interval::used)
        .def_prop_ro("slots", &Interval::slots)
        .def("run", &Interval::run, nb::arg("speed").noconvert(), nb::arg("accel").noconvert(),
             nb::arg("gap").noconvert(), nb::arg("leader_speed").noconvert(), nb::arg("leader_slot").noconvert(),
             nb::arg("role").noconvert(),
             nb::arg("collisions").noconvert(), nb::arg("arrivals").noconvert(), nb::arg("equipped").noconvert(),
             nb::arg("length").noconvert(), nb::arg("sigma").noconvert(), nb::arg("serial").noconvert(),
             nb::arg("previous_used"));

    m.def(
        "start",
        [](const std::vector<std::string>& command) {
            nb::gil_scoped_release release;
            Simulation::start(command);
        },
        nb::arg("command"));
    m.def(
        "load",
        [](const std::vector<std::string>& args) {
            nb::gil_scoped_release release;
            Simulation::load(args);
        },
        nb::arg("args"));
    m.def("close", []() { Simulation::close(); });
    m.def("is_loaded", []() { return Simulation::isLoaded(); });
    m.def("time", []() { return Simulation::getTime(); });
    m.def("parameter", &Simulation::getParameter, nb::arg("object_id"), nb::arg("key"));
    m.def("runtime_version", []() { return Simulation::getVersion().second; });
    m.def("vehicle_positions", []() {
        std::vector<std::tuple<std::string, int, double, double>> out;
        for (const std::string& id : Vehicle::getIDList()) {
            out.emplace_back(Vehicle::getRoadID(id), Vehicle::getLaneIndex(id), Vehicle::getLanePosition(id),
                             Vehicle::getSpeed(id));
        }
        return out;
    });
    // (type id, x, y, angle, length) of every vehicle, junctions included: what a drawn frame needs
    m.def("vehicle_placements", []() {
        std::vector<std::tuple<std::string, double, double, double, double>> out;
        for (const std::string& id : Vehicle::getIDList()) {
            const libsumo::TraCIPosition position = Vehicle::getPosition(id);
            out.emplace_back(Vehicle::getTypeID(id), position.x, position.y, Vehicle::getAngle(id),
                             Vehicle::getLength(id));
        }
        return out;
    });
    bind_measures(m);
    m.def("_py_hypot", &py_hypot, nb::arg("x"), nb::arg("y"));  // for the test that it is math.hypot
    bind_reference_loop(m);
}
