// The per-sub-step work of TrafficMeter.measure in C++, for the native backend.
//
// saint_torchrl/environment/traffic.py (TrafficMeter._measure_python), surrogates.py and
// measures.py are the specification: every value written here must equal what numpy computes
// there, bit for bit (tests/environment/test_native_measures.py compares both on real
// intervals). Hence the odd spellings: float32 arithmetic wherever numpy 2 keeps float32 (a
// Python float beside a float32 array or scalar is cast to float32 first, NEP 50), double
// where Python computes in double, and numpy's pairwise summation for every float sum over a
// 1-D array (np.sum's order, not a running sum). On the env's arrays numpy's cost is per call,
// not per element: a few hundred calls a decision, which this does in one.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/unordered_map.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace nb = nanobind;

namespace {

template <typename T, typename Dims>
using Array = nb::ndarray<T, Dims, nb::c_contig, nb::device::cpu>;
using Steps = Array<float, nb::ndim<2>>;
using Roles = Array<int8_t, nb::ndim<2>>;
using Leaders = Array<int32_t, nb::ndim<2>>;
using Counts = Array<int64_t, nb::ndim<1>>;
using Flags = Array<bool, nb::ndim<1>>;
using Floats = Array<float, nb::ndim<1>>;
using FloatBlock = Array<float, nb::ndim<3>>;  // [rows, K, S]
using FlagBlock = Array<bool, nb::ndim<3>>;
using SlotFloats = Array<float, nb::ndim<2>>;  // [rows, S]
using SlotFlags = Array<bool, nb::ndim<2>>;

constexpr float INF = std::numeric_limits<float>::infinity();
constexpr float NaN = std::numeric_limits<float>::quiet_NaN();

// numpy's pairwise summation of float32 (loops_utils.h: PW_BLOCKSIZE 128, eight accumulators).
float pairwise(const float* a, size_t n) {
    if (n < 8) {
        float res = 0.0f;
        for (size_t i = 0; i < n; ++i) res += a[i];
        return res;
    }
    if (n <= 128) {
        float r[8];
        for (int j = 0; j < 8; ++j) r[j] = a[j];
        size_t i = 8;
        for (; i < n - (n % 8); i += 8) {
            for (int j = 0; j < 8; ++j) r[j] += a[i + j];
        }
        float res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) res += a[i];
        return res;
    }
    size_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

// values.sum() of a float32 array: the reduction starts from add's identity 0.
float numpy_sum(const std::vector<float>& values) { return 0.0f + pairwise(values.data(), values.size()); }

// measures.masked_mean on the selected values (in numpy's row-major order): 0 when none.
float masked_mean(const std::vector<float>& selected) {
    return selected.empty() ? 0.0f : numpy_sum(selected) / static_cast<float>(selected.size());
}

// np.maximum / np.minimum of two float32 (their scalar loops: the first unless the second wins).
float np_maximum(float a, float b) { return (a >= b || std::isnan(a)) ? a : b; }
float np_minimum(float a, float b) { return (a <= b || std::isnan(a)) ? a : b; }

// The row names of the blocks below, in the order they are written (traffic.py checks its schema against them).
const std::vector<std::string> STEP_FLOATS = {"time_to_collision", "speed", "accel", "gap", "leader_speed",
                                              "drac", "mdrac", "time_headway", "post_encroachment_time"};
const std::vector<std::string> STEP_FLAGS = {"near_collision", "valid", "mainline"};
const std::vector<std::string> SLOT_FLOATS = {"jerk", "tet", "tit"};
const std::vector<std::string> SLOT_FLAGS = {"equipped", "jerk_valid"};
const std::vector<std::string> DECISION_FLOATS = {"mean_speed", "mean_abs_accel", "mean_abs_jerk", "travel_time",
                                                  "congested_travel_time", "segment_delay", "congested_delay",
                                                  "tet_total", "tit_total"};
const std::vector<std::string> DECISION_COUNTS = {"near_collisions", "collisions", "equipped_collisions", "vehicles",
                                                  "arrivals", "drac_exceedances", "mdrac_exceedances",
                                                  "hard_brakings", "pet_conflicts"};
constexpr size_t FEATURES = 11;  // the observation's features 0-10; TTC* and the gap (11, 12) are Python's
enum StepFloat { TTC, SPEED, ACCEL, GAP, LEADER_SPEED, DRAC, MDRAC, HEADWAY, PET };
enum StepFlag { NEAR, VALID, MAINLINE };

// TrafficMeter's settings, as it holds them (Python floats: doubles), in SETTINGS' order.
const std::vector<std::string> SETTINGS = {
    "decision_interval", "near_collision_gap", "reaction_time", "ttc_exposure", "drac",        "mdrac",
    "hard_braking",      "pet",                "segment_length", "congested_speed", "speed_limit", "mainline_km",
    "non_mainline_km",   "ramp_length",        "max_accel",     "max_decel",    "delay_speed_floor",
    "jam_density",       "headway_cap",        "length_scale",  "ramp_scale",   "gap_cap"};
struct Settings {
    double decision_interval, near_collision_gap;
    double reaction_time, ttc_exposure, drac, mdrac, hard_braking, pet;  // SafetyThresholds
    double segment_length, congested_speed, speed_limit, mainline_km, non_mainline_km, ramp_length;
    double max_accel, max_decel, delay_speed_floor;
    double jam_density, headway_cap, length_scale, ramp_scale, gap_cap;  // traffic.py's normalisations
};

// TrafficMeter's state across intervals (jerk) and SurrogateMeter's (the previous sub-step, for PET).
class Meter {
public:
    // settings: every name of SETTINGS, no other (TrafficMeter's fields and traffic.py's constants)
    explicit Meter(const std::unordered_map<std::string, double>& settings) {
        if (settings.size() != SETTINGS.size()) {
            throw std::invalid_argument("Meter needs exactly its " + std::to_string(SETTINGS.size()) + " settings");
        }
        double* fields[] = {&s_.decision_interval, &s_.near_collision_gap, &s_.reaction_time, &s_.ttc_exposure,
                            &s_.drac,              &s_.mdrac,              &s_.hard_braking,  &s_.pet,
                            &s_.segment_length,    &s_.congested_speed,    &s_.speed_limit,   &s_.mainline_km,
                            &s_.non_mainline_km,   &s_.ramp_length,        &s_.max_accel,     &s_.max_decel,
                            &s_.delay_speed_floor, &s_.jam_density,        &s_.headway_cap,   &s_.length_scale,
                            &s_.ramp_scale,        &s_.gap_cap};
        for (size_t i = 0; i < SETTINGS.size(); ++i) {
            const auto it = settings.find(SETTINGS[i]);
            if (it == settings.end()) throw std::invalid_argument("Meter: missing setting " + SETTINGS[i]);
            *fields[i] = it->second;
        }
        if (!(s_.decision_interval > 0)) throw std::invalid_argument("decision_interval must be > 0 s");
    }

    void reset() {
        last_accel_.clear();  // sized by the first record of the episode
    }

    void measure(Steps speed, Steps accel, Steps gap, Steps leader_speed, Leaders leader_slot, Roles role,
                 Counts collisions, Counts arrivals, Flags equipped, Floats length, Floats sigma, Counts serial,
                 int used, int64_t equipped_collisions, FloatBlock floats, FlagBlock flags, SlotFloats slot_floats,
                 SlotFlags slot_flags, Counts vehicle, Floats decision_floats, Counts counts, Floats observation) {
        const size_t K = speed.shape(0), S = speed.shape(1);
        check(K > 0 && S > 0, "the record must have sub-steps and slots");
        for (const auto* a : {&accel, &gap, &leader_speed}) check(a->shape(0) == K && a->shape(1) == S, "record");
        check(leader_slot.shape(0) == K && leader_slot.shape(1) == S && role.shape(0) == K && role.shape(1) == S,
              "record");
        check(collisions.shape(0) == K && arrivals.shape(0) == K, "record counts");
        check(equipped.shape(0) == S && length.shape(0) == S && sigma.shape(0) == S && serial.shape(0) == S,
              "record statics");
        check(floats.shape(0) == STEP_FLOATS.size() && floats.shape(1) == K && floats.shape(2) == S, "floats");
        check(flags.shape(0) == STEP_FLAGS.size() && flags.shape(1) == K && flags.shape(2) == S, "flags");
        check(slot_floats.shape(0) == SLOT_FLOATS.size() && slot_floats.shape(1) == S, "slot_floats");
        check(slot_flags.shape(0) == SLOT_FLAGS.size() && slot_flags.shape(1) == S, "slot_flags");
        check(vehicle.shape(0) == S && decision_floats.shape(0) == DECISION_FLOATS.size(), "vehicle/decision_floats");
        check(counts.shape(0) == DECISION_COUNTS.size() && observation.shape(0) == FEATURES, "counts/observation");
        check(used >= 0 && static_cast<size_t>(used) <= S, "record.used must be in [0, slots]");
        if (last_accel_.empty()) start(S);
        check(last_accel_.size() == S, "the record's slots changed within an episode");
        nb::gil_scoped_release release;
        run(K, S, std::max<size_t>(static_cast<size_t>(used), 1), speed.data(), accel.data(), gap.data(),
            leader_speed.data(), leader_slot.data(), role.data(), serial.data(), floats.data(), flags.data());
        finish(K, S, n_, collisions.data(), arrivals.data(), equipped.data(), length.data(), sigma.data(),
               serial.data(), equipped_collisions, floats.data(), flags.data(), slot_floats.data(), slot_flags.data(),
               vehicle.data(), decision_floats.data(), counts.data(), observation.data());
    }

private:
    static void check(bool ok, const char* what) {
        if (!ok) throw std::invalid_argument(std::string("native measures: bad shape or value: ") + what);
    }

    // A new episode's state: no previous interval (what TrafficMeter.reset leaves: None).
    void start(size_t S) {
        last_accel_.assign(S, NaN);
        last_serial_.assign(S, -1);
        row_mainline_.assign(S, 0);
        row_valid_.assign(S, 0);
        row_leader_.assign(S, -1);
        row_gap_.assign(S, INF);
        row_speed_.assign(S, 0.0f);
        row_leader_speed_.assign(S, 0.0f);
        row_serial_.assign(S, -1);
    }

    // The per-(sub-step, slot) measures (TrafficMeter.measure's and SurrogateMeter.measure's arrays).
    void run(size_t K, size_t S, size_t n, const float* sp_in, const float* ac_in, const float* gp_in,
             const float* ls_in, const int32_t* ld_in, const int8_t* ro_in, const int64_t* serial, float* F,
             bool* B) {
        n_ = n;
        const float near_gap = static_cast<float>(s_.near_collision_gap);
        const float reaction = static_cast<float>(s_.reaction_time);
        const float exposure = static_cast<float>(s_.ttc_exposure);
        const float drac_limit = static_cast<float>(s_.drac), mdrac_limit = static_cast<float>(s_.mdrac);
        const float braking = static_cast<float>(-s_.hard_braking);
        const float floor = static_cast<float>(s_.delay_speed_floor);
        const float headway_cap = static_cast<float>(s_.headway_cap);
        const float min_speed = 0.1f;  // measures.time_headway's min_speed
        const size_t plane = K * S;
        exposed_count_.assign(n, 0);
        tit_sum_.assign(n, 0.0f);
        for (auto* v : {&sel_speed_, &sel_abs_accel_, &sel_pos_accel_, &sel_neg_accel_, &sel_headway_,
                        &sel_mainline_speed_, &sel_pace_}) {
            v->clear();
        }
        if (n == 1) tit_column_.clear();
        near_ = drac_over_ = mdrac_over_ = hard_ = pet_conflicts_ = 0;
        // the schema's fills beyond the slots in use, row by row (contiguous runs: the bulk of the bytes)
        const float fills[] = {INF, 0.0f, 0.0f, INF, 0.0f, 0.0f, 0.0f, INF, INF};  // StepFloat's order
        for (size_t k = 0; k < K; ++k) {
            for (size_t r = 0; r < STEP_FLOATS.size(); ++r) std::fill_n(F + r * plane + k * S + n, S - n, fills[r]);
            for (size_t r = 0; r < STEP_FLAGS.size(); ++r) std::fill_n(B + r * plane + k * S + n, S - n, false);
        }
        for (size_t k = 0; k < K; ++k) {
            for (size_t j = 0; j < n; ++j) {
                const size_t i = k * S + j;
                const bool valid = ro_in[i] >= 0, mainline = ro_in[i] == 0;
                const float sp = valid ? sp_in[i] : 0.0f;
                const float ac = valid ? ac_in[i] : 0.0f;
                const float g = valid ? gp_in[i] : INF;
                const float raw_leader = ls_in[i];
                // measures.time_to_collision (on the leader's speed as read, NaN where none)
                const float closing_raw = sp - raw_leader;
                const bool ttc_defined = closing_raw > 0 && std::isfinite(g);
                const float ttc = ttc_defined ? (g > 0 ? g : 0.0f) / closing_raw : INF;
                const bool near = (g < near_gap) && (sp > raw_leader) && valid;
                const float leader = std::isfinite(g) ? raw_leader : 0.0f;
                // measures.deceleration_rate_to_avoid_crash and modified_drac, on the leader's speed 0 where none
                const float closing = sp - leader;
                float drac = 0.0f;
                if (closing > 0 && std::isfinite(g)) drac = g <= 0 ? INF : 0.5f * closing * closing / g;
                float mdrac = 0.0f;
                if (std::isfinite(ttc) && closing > 0) mdrac = ttc <= reaction ? INF : 0.5f * closing / (ttc - reaction);
                // measures.ttc_exposure: TET's and TIT's integrands (the shortfall before the valid mask)
                const bool exposed_any = ttc >= 0 && ttc <= exposure;
                const float shortfall = exposed_any ? exposure - ttc : 0.0f;
                const bool exposed = exposed_any && valid;
                // measures.time_headway
                const bool moving = sp > min_speed && std::isfinite(g);
                const float headway = moving ? g / sp : INF;
                F[TTC * plane + i] = ttc;
                F[SPEED * plane + i] = sp;
                F[ACCEL * plane + i] = ac;
                F[GAP * plane + i] = g;
                F[LEADER_SPEED * plane + i] = leader;
                F[DRAC * plane + i] = drac;
                F[MDRAC * plane + i] = mdrac;
                F[HEADWAY * plane + i] = headway;
                B[NEAR * plane + i] = near;
                B[VALID * plane + i] = valid;
                B[MAINLINE * plane + i] = mainline;
                exposed_count_[j] += exposed;
                const float integrand = shortfall * (exposed ? 1.0f : 0.0f);  // shortfall * exposed
                tit_sum_[j] += integrand;  // .sum(0) of [K, n]: row after row
                if (n == 1) tit_column_.push_back(integrand);  // .sum(0) of [K, 1]: numpy's pairwise reduction
                near_ += near;
                if (valid) {
                    drac_over_ += drac > drac_limit;
                    mdrac_over_ += mdrac > mdrac_limit;
                    hard_ += ac < braking;
                    sel_speed_.push_back(sp);
                    sel_abs_accel_.push_back(std::fabs(ac));
                    sel_pos_accel_.push_back(np_maximum(ac, 0.0f));
                    sel_neg_accel_.push_back(np_maximum(-ac, 0.0f));
                    sel_pace_.push_back(1.0f / np_maximum(sp, floor));
                    if (std::isfinite(headway)) sel_headway_.push_back(np_minimum(headway, headway_cap));
                }
                if (mainline) sel_mainline_speed_.push_back(sp);
            }
        }
        if (n == 1) tit_sum_[0] = 0.0f + pairwise(tit_column_.data(), tit_column_.size());
        post_encroachment(K, S, n, ld_in, serial, F, B);
    }

    // SurrogateMeter._post_encroachment and measures.post_encroachment_times: the PET of every change
    // between a non-mainline and a mainline lane, with the previous interval's last sub-step in front.
    void post_encroachment(size_t K, size_t S, size_t n, const int32_t* ld_in, const int64_t* serial, float* F,
                           bool* B) {
        const size_t plane = K * S;
        const float pet_limit = static_cast<float>(s_.pet);
        const float* gap = F + GAP * plane;
        const float* speed = F + SPEED * plane;
        const float* leader_speed = F + LEADER_SPEED * plane;
        const bool* valid = B + VALID * plane;
        const bool* mainline = B + MAINLINE * plane;
        float* pet = F + PET * plane;
        // row r of the [K + 1] arrays: r = 0 the previous interval's last sub-step (the same vehicles only)
        auto is_valid = [&](size_t r, size_t j) {
            return r == 0 ? row_valid_[j] && row_serial_[j] == serial[j] && serial[j] >= 0 : valid[(r - 1) * S + j];
        };
        auto is_mainline = [&](size_t r, size_t j) -> bool {
            return r == 0 ? row_mainline_[j] : mainline[(r - 1) * S + j];
        };
        auto leader_of = [&](size_t r, size_t j) -> int32_t {
            return r == 0 ? row_leader_[j] : (valid[(r - 1) * S + j] ? ld_in[(r - 1) * S + j] : -1);
        };
        auto gap_of = [&](size_t r, size_t j) { return r == 0 ? row_gap_[j] : gap[(r - 1) * S + j]; };
        auto speed_of = [&](size_t r, size_t j) { return r == 0 ? row_speed_[j] : speed[(r - 1) * S + j]; };
        for (size_t k = 0; k < K; ++k) {
            for (size_t j = 0; j < n; ++j) {
                const size_t row = k + 1;
                pet[k * S + j] = INF;
                if (!(is_valid(row, j) && is_valid(row - 1, j) && is_mainline(row, j) != is_mainline(row - 1, j))) {
                    continue;
                }
                bool found = false;
                float best = INF;
                auto offer = [&](float time) {  // Python's min(times): the first of the smallest
                    if (!found || time < best) best = time;
                    found = true;
                };
                size_t partner = row - 1;  // a diverge: the follower it leaves behind on the mainline
                if (is_mainline(row, j)) {  // a merge: its new leader, then its new follower
                    const float g = gap[k * S + j], ls = leader_speed[k * S + j];
                    if (std::isfinite(g) && ls > 0) offer(g / ls);
                    partner = row;
                }
                for (size_t f = 0; f < n; ++f) {
                    if (leader_of(partner, f) == static_cast<int32_t>(j) && is_valid(partner, f) &&
                        speed_of(partner, f) > 0) {
                        offer(gap_of(partner, f) / speed_of(partner, f));
                    }
                }
                if (found) pet[k * S + j] = best;
            }
        }
        for (size_t k = 0; k < K; ++k) {
            for (size_t j = 0; j < n; ++j) pet_conflicts_ += pet[k * S + j] < pet_limit;
        }
        // the last sub-step, padded with the fills, for the next interval
        const size_t last = (K - 1) * S;
        for (size_t j = 0; j < S; ++j) {
            const bool in_use = j < n;
            row_mainline_[j] = in_use && mainline[last + j];
            row_valid_[j] = in_use && valid[last + j];
            row_leader_[j] = in_use ? leader_of(K, j) : -1;
            row_gap_[j] = in_use ? gap[last + j] : INF;
            row_speed_[j] = in_use ? speed[last + j] : 0.0f;
            row_leader_speed_[j] = in_use ? leader_speed[last + j] : 0.0f;
            row_serial_[j] = serial[j];
        }
    }

    // Jerk, the per-slot and per-decision values and the observation's features 0-10.
    void finish(size_t K, size_t S, size_t n, const int64_t* collisions, const int64_t* arrivals,
                const bool* equipped, const float* length, const float* sigma, const int64_t* serial,
                int64_t equipped_collisions, const float* F, const bool* B, float* slot_floats, bool* slot_flags,
                int64_t* vehicle, float* decision, int64_t* counts, float* obs) {
        const size_t plane = K * S, last = (K - 1) * S;
        const float interval = static_cast<float>(s_.decision_interval);
        const float dt = static_cast<float>(s_.decision_interval / static_cast<double>(K));
        float* jerk = slot_floats;
        float* tet = slot_floats + S;
        float* tit = slot_floats + 2 * S;
        bool* jerk_valid = slot_flags + S;
        sel_jerk_.clear();
        for (size_t j = 0; j < S; ++j) {
            const float end_accel = (j < n && B[VALID * plane + last + j]) ? F[ACCEL * plane + last + j] : NaN;
            const bool ok = serial[j] >= 0 && serial[j] == last_serial_[j] && std::isfinite(end_accel) &&
                            std::isfinite(last_accel_[j]);
            jerk_valid[j] = ok;
            jerk[j] = ok ? (end_accel - last_accel_[j]) / interval : 0.0f;
            if (ok) sel_jerk_.push_back(std::fabs(jerk[j]));
            last_accel_[j] = end_accel;
            last_serial_[j] = serial[j];
            slot_flags[j] = equipped[j];
            vehicle[j] = serial[j];
            tet[j] = j < n ? static_cast<float>(exposed_count_[j]) * dt : 0.0f;
            tit[j] = j < n ? tit_sum_[j] * dt : 0.0f;
        }
        std::vector<float>& tets = sel_tet_;
        std::vector<float>& tits = sel_tit_;
        tets.assign(tet, tet + n);
        tits.assign(tit, tit + n);
        const double L = s_.segment_length;
        const float mainline_speed = sel_mainline_speed_.empty() ? static_cast<float>(s_.speed_limit)
                                                                 : masked_mean(sel_mainline_speed_);
        const float L32 = static_cast<float>(L);
        decision[0] = masked_mean(sel_speed_);
        decision[1] = masked_mean(sel_abs_accel_);
        decision[2] = masked_mean(sel_jerk_);
        // measures.travel_time: an empty mainline flows freely
        decision[3] = mainline_speed > 0 ? L32 / np_maximum(mainline_speed, 1e-6f) : INF;
        decision[4] = static_cast<float>(L / s_.congested_speed);
        // measures.mean_delay: float(length * masked_mean(pace)) - length / free_speed, in double
        decision[5] = sel_speed_.empty()
                          ? 0.0f
                          : static_cast<float>(static_cast<double>(L32 * masked_mean(sel_pace_)) - L / s_.speed_limit);
        decision[6] = static_cast<float>(L / s_.congested_speed - L / s_.speed_limit);
        decision[7] = numpy_sum(tets);
        decision[8] = numpy_sum(tits);
        int64_t collided = 0, arrived = 0;
        for (size_t k = 0; k < K; ++k) {
            collided += collisions[k];
            arrived += arrivals[k];
        }
        // the end of the interval: who is where, for the counts and the features
        sel_gap_.clear();
        sel_sigma_.clear();
        sel_length_.clear();
        sel_end_mainline_speed_.clear();
        sel_end_other_speed_.clear();
        int64_t present = 0, on_mainline = 0, elsewhere = 0;
        for (size_t j = 0; j < n; ++j) {
            if (!B[VALID * plane + last + j]) continue;
            ++present;
            sel_gap_.push_back(F[GAP * plane + last + j]);
            sel_sigma_.push_back(sigma[j]);
            sel_length_.push_back(length[j]);
            if (B[MAINLINE * plane + last + j]) {
                ++on_mainline;
                sel_end_mainline_speed_.push_back(F[SPEED * plane + last + j]);
            } else {
                ++elsewhere;
                sel_end_other_speed_.push_back(F[SPEED * plane + last + j]);
            }
        }
        const int64_t values[] = {near_,        collided,   equipped_collisions, present, arrived, drac_over_,
                                  mdrac_over_, hard_, pet_conflicts_};
        std::copy(std::begin(values), std::end(values), counts);
        const float gap_cap = static_cast<float>(s_.gap_cap);
        float min_gap_feature = 1.0f;  // min(inf, GAP_CAP) / GAP_CAP where no vehicle has a gap
        if (!sel_gap_.empty()) {
            float min_gap = sel_gap_[0];
            for (const float g : sel_gap_) min_gap = np_minimum(min_gap, g);  // np.min
            min_gap_feature = gap_cap < min_gap ? static_cast<float>(s_.gap_cap / s_.gap_cap) : min_gap / gap_cap;
        }
        const float speed_limit = static_cast<float>(s_.speed_limit);
        obs[0] = masked_mean(sel_pos_accel_) / static_cast<float>(s_.max_accel);
        obs[1] = masked_mean(sel_neg_accel_) / static_cast<float>(s_.max_decel);
        obs[2] = masked_mean(sel_headway_) / static_cast<float>(s_.headway_cap);
        obs[3] = masked_mean(sel_sigma_);
        obs[4] = min_gap_feature;
        obs[5] = masked_mean(sel_length_) / static_cast<float>(s_.length_scale);
        obs[6] = static_cast<float>(static_cast<double>(on_mainline) / s_.mainline_km / s_.jam_density);
        obs[7] = masked_mean(sel_end_mainline_speed_) / speed_limit;
        obs[8] = s_.non_mainline_km > 0
                     ? static_cast<float>(static_cast<double>(elsewhere) / s_.non_mainline_km / s_.jam_density)
                     : 0.0f;
        obs[9] = masked_mean(sel_end_other_speed_) / speed_limit;
        obs[10] = static_cast<float>(s_.ramp_length / s_.ramp_scale);
    }

    Settings s_;
    size_t n_ = 1;
    // state across intervals: jerk's end accelerations, PET's previous sub-step
    std::vector<float> last_accel_;
    std::vector<int64_t> last_serial_;
    std::vector<uint8_t> row_mainline_, row_valid_;
    std::vector<int32_t> row_leader_;
    std::vector<float> row_gap_, row_speed_, row_leader_speed_;
    std::vector<int64_t> row_serial_;
    // this interval's partial results (members: no allocation per decision)
    std::vector<int64_t> exposed_count_;
    std::vector<float> tit_sum_, tit_column_;
    std::vector<float> sel_speed_, sel_abs_accel_, sel_pos_accel_, sel_neg_accel_, sel_headway_, sel_mainline_speed_,
        sel_pace_, sel_jerk_, sel_tet_, sel_tit_, sel_gap_, sel_sigma_, sel_length_, sel_end_mainline_speed_,
        sel_end_other_speed_;
    int64_t near_ = 0, drac_over_ = 0, mdrac_over_ = 0, hard_ = 0, pet_conflicts_ = 0;
};

}  // namespace

// Called from interval.cpp's NB_MODULE: the Meter class and its row names.
void bind_measures(nb::module_& m) {
    m.attr("MEASURE_ROWS") = nb::make_tuple(STEP_FLOATS, STEP_FLAGS, SLOT_FLOATS, SLOT_FLAGS, DECISION_FLOATS,
                                            DECISION_COUNTS, FEATURES);
    m.attr("MEASURE_SETTINGS") = nb::cast(SETTINGS);
    nb::class_<Meter>(m, "Meter")
        .def(nb::init<const std::unordered_map<std::string, double>&>(), nb::arg("settings"))
        .def("reset", &Meter::reset)
        .def("measure", &Meter::measure, nb::arg("speed").noconvert(), nb::arg("accel").noconvert(),
             nb::arg("gap").noconvert(), nb::arg("leader_speed").noconvert(), nb::arg("leader_slot").noconvert(),
             nb::arg("role").noconvert(), nb::arg("collisions").noconvert(), nb::arg("arrivals").noconvert(),
             nb::arg("equipped").noconvert(), nb::arg("length").noconvert(), nb::arg("sigma").noconvert(),
             nb::arg("serial").noconvert(), nb::arg("used"), nb::arg("equipped_collisions"),
             nb::arg("floats").noconvert(), nb::arg("flags").noconvert(), nb::arg("slot_floats").noconvert(),
             nb::arg("slot_flags").noconvert(), nb::arg("vehicle").noconvert(),
             nb::arg("decision_floats").noconvert(), nb::arg("counts").noconvert(),
             nb::arg("observation").noconvert());
}
