// The benchmarks' bare C++ loop over one episode: the floor the native backend's overhead is
// measured against (benchmarks/env_overhead.py and the others, through
// saint_torchrl/environment/sumo/reference_loop.py). No backend calls it.
//
// Compiled into _sumocpp beside interval.cpp, on the same libsumocpp, so that its floor is the
// same copy of SUMO, compiled the same way, as the interval loop it is compared with.
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <libsumo/Simulation.h>
#include <libsumo/Vehicle.h>
#include <libsumo/VehicleType.h>

#include <chrono>
#include <string>
#include <unordered_set>
#include <vector>

namespace nb = nanobind;
using libsumo::Simulation;
using libsumo::Vehicle;
using libsumo::VehicleType;

namespace {

volatile double raw_sink = 0.0;  // where raw_episode's reads end up, so none is optimised away

// The bare loops of benchmarks/env_overhead.py, as reference_loop.py's Python loop on libsumo:
// the same command line and gap commands; with reads, the same getters as Interval::run but no
// slots, no arrays and no measures. Returns the wall time in s, start included.
double raw_episode(const std::vector<std::string>& command, const std::vector<double>& gaps, int steps_per_decision,
                   double initial_gap, const std::vector<std::string>& equipped_types, bool reads,
                   double leader_lookahead) {
    nb::gil_scoped_release release;
    const auto begin = std::chrono::steady_clock::now();
    Simulation::start(command);
    double sink = 0.0;
    try {
        double gap = initial_gap;
        for (const std::string& type : equipped_types) {
            VehicleType::setMinGap(type, gap);
        }
        std::unordered_set<std::string> present;
        for (const double commanded : gaps) {
            if (commanded != gap) {
                gap = commanded;
                for (const std::string& type : equipped_types) {
                    VehicleType::setMinGap(type, gap);
                }
            }
            for (int k = 0; k < steps_per_decision; ++k) {
                Simulation::step();
                if (!reads) {
                    continue;
                }
                for (const std::string& id : Simulation::getDepartedIDList()) {
                    sink += static_cast<double>(Vehicle::getTypeID(id).size());
                    present.insert(id);
                }
                for (const std::string& id : Simulation::getArrivedIDList()) {
                    present.erase(id);
                }
                sink += static_cast<double>(Simulation::getCollisions().size());
                for (const std::string& id : present) {
                    sink += Vehicle::getSpeed(id) + Vehicle::getAcceleration(id);
                    sink += static_cast<double>(Vehicle::getLaneID(id).size());
                    sink += Vehicle::getLeader(id, leader_lookahead).second;
                }
            }
        }
    } catch (...) {
        Simulation::close();
        throw;
    }
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
    Simulation::close();
    raw_sink = sink;
    return elapsed;
}

}  // namespace

// Called from interval.cpp's NB_MODULE: a free function of the module, beside the backend's Interval.
void bind_reference_loop(nb::module_& m) {
    m.def("raw_episode", &raw_episode, nb::arg("command"), nb::arg("gaps"), nb::arg("steps_per_decision"),
          nb::arg("initial_gap"), nb::arg("equipped_types"), nb::arg("reads"), nb::arg("leader_lookahead"));
}
