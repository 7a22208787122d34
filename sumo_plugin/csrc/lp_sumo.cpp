// C shim over libsumo / libtraci: see lp_sumo.h. Built by build.rs with the `cc` crate.
#include "lp_sumo.h"

#ifdef LP_USE_TRACI
#include <libsumo/libtraci.h>
namespace api = libtraci;
#else
#include <libsumo/libsumo.h>
namespace api = libsumo;
#endif

#include <cmath>
#include <exception>
#include <string>
#include <vector>

namespace {

thread_local std::string last_error;
thread_local std::string string_out;
thread_local std::vector<double> doubles_out;

// Runs `body`, turning every C++ exception into LP_ERROR plus a message.
template <typename F>
int guarded(const char* what, F&& body) {
    try {
        last_error.clear();
        body();
        return LP_OK;
    } catch (const std::exception& e) {
        last_error = std::string(what) + ": " + e.what();
    } catch (...) {
        last_error = std::string(what) + ": unknown C++ exception";
    }
    return LP_ERROR;
}

void put_string(const std::string& s, const char** out) {
    string_out = s;
    *out = string_out.c_str();
}

void put_list(const std::vector<std::string>& items, const char** out, size_t* count) {
    string_out.clear();
    for (const auto& s : items) {
        string_out.append(s);
        string_out.push_back('\0');
    }
    *out = string_out.data();
    *count = items.size();
}

}  // namespace

extern "C" {

const char* lp_last_error(void) { return last_error.c_str(); }

int lp_is_libsumo(void) {
#ifdef LP_USE_TRACI
    return 0;
#else
    return 1;
#endif
}

int lp_simulation_start(const char* binary, const char* const* args, size_t n_args) {
    return guarded("Simulation.start", [&] {
        std::vector<std::string> cmd;
#ifdef LP_USE_TRACI
        cmd.emplace_back(binary != nullptr ? binary : "sumo");
        for (size_t i = 0; i < n_args; ++i) cmd.emplace_back(args[i]);
        api::Simulation::start(cmd);
#else
        (void)binary;
        for (size_t i = 0; i < n_args; ++i) cmd.emplace_back(args[i]);
        api::Simulation::load(cmd);
#endif
    });
}

int lp_simulation_step(double target_time) {
    return guarded("Simulation.step", [&] { api::Simulation::step(target_time); });
}

int lp_simulation_close(void) {
    return guarded("Simulation.close", [&] { api::Simulation::close(); });
}

int lp_simulation_time(double* out) {
    return guarded("Simulation.getTime", [&] { *out = api::Simulation::getTime(); });
}

int lp_simulation_delta_t(double* out) {
    return guarded("Simulation.getDeltaT", [&] { *out = api::Simulation::getDeltaT(); });
}

int lp_simulation_min_expected(int* out) {
    return guarded("Simulation.getMinExpectedNumber", [&] { *out = api::Simulation::getMinExpectedNumber(); });
}

int lp_simulation_departed(const char** out, size_t* count) {
    return guarded("Simulation.getDepartedIDList", [&] { put_list(api::Simulation::getDepartedIDList(), out, count); });
}

int lp_simulation_arrived(const char** out, size_t* count) {
    return guarded("Simulation.getArrivedIDList", [&] { put_list(api::Simulation::getArrivedIDList(), out, count); });
}

int lp_simulation_colliding(const char** out, size_t* count) {
    return guarded("Simulation.getCollidingVehiclesIDList",
                   [&] { put_list(api::Simulation::getCollidingVehiclesIDList(), out, count); });
}

int lp_simulation_distance_road(const char* edge1, double pos1, const char* edge2, double pos2, double* out) {
    return guarded("Simulation.getDistanceRoad",
                   [&] { *out = api::Simulation::getDistanceRoad(edge1, pos1, edge2, pos2, true); });
}

int lp_vehicletype_ids(const char** out, size_t* count) {
    return guarded("VehicleType.getIDList", [&] { put_list(api::VehicleType::getIDList(), out, count); });
}

int lp_vehicle_ids(const char** out, size_t* count) {
    return guarded("Vehicle.getIDList", [&] { put_list(api::Vehicle::getIDList(), out, count); });
}

int lp_vehicle_type(const char* veh, const char** out) {
    return guarded("Vehicle.getTypeID", [&] { put_string(api::Vehicle::getTypeID(veh), out); });
}

int lp_vehicle_speed(const char* veh, double* out) {
    return guarded("Vehicle.getSpeed", [&] { *out = api::Vehicle::getSpeed(veh); });
}

int lp_vehicle_lane_position(const char* veh, double* out) {
    return guarded("Vehicle.getLanePosition", [&] { *out = api::Vehicle::getLanePosition(veh); });
}

int lp_vehicle_road_id(const char* veh, const char** out) {
    return guarded("Vehicle.getRoadID", [&] { put_string(api::Vehicle::getRoadID(veh), out); });
}

int lp_vehicle_lane_id(const char* veh, const char** out) {
    return guarded("Vehicle.getLaneID", [&] { put_string(api::Vehicle::getLaneID(veh), out); });
}

int lp_vehicle_route_index(const char* veh, int* out) {
    return guarded("Vehicle.getRouteIndex", [&] { *out = api::Vehicle::getRouteIndex(veh); });
}

int lp_vehicle_route(const char* veh, const char** out, size_t* count) {
    return guarded("Vehicle.getRoute", [&] { put_list(api::Vehicle::getRoute(veh), out, count); });
}

int lp_vehicle_position3d(const char* veh, double* x, double* y, double* z) {
    return guarded("Vehicle.getPosition3D", [&] {
        const libsumo::TraCIPosition p = api::Vehicle::getPosition3D(veh);
        *x = p.x;
        *y = p.y;
        *z = p.z;
    });
}

int lp_vehicle_slope_deg(const char* veh, double* out) {
    return guarded("Vehicle.getSlope", [&] { *out = api::Vehicle::getSlope(veh); });
}

int lp_vehicle_length(const char* veh, double* out) {
    return guarded("Vehicle.getLength", [&] { *out = api::Vehicle::getLength(veh); });
}

int lp_vehicle_min_gap(const char* veh, double* out) {
    return guarded("Vehicle.getMinGap", [&] { *out = api::Vehicle::getMinGap(veh); });
}

int lp_vehicle_distance(const char* veh, double* out) {
    return guarded("Vehicle.getDistance", [&] { *out = api::Vehicle::getDistance(veh); });
}

int lp_vehicle_fuel_mg_per_s(const char* veh, double* out) {
    return guarded("Vehicle.getFuelConsumption", [&] { *out = api::Vehicle::getFuelConsumption(veh); });
}

int lp_vehicle_leader(const char* veh, double range, int* found, const char** leader, double* gap) {
    return guarded("Vehicle.getLeader", [&] {
        const std::pair<std::string, double> res = api::Vehicle::getLeader(veh, range);
        *found = res.first.empty() ? 0 : 1;
        *gap = res.second;
        put_string(res.first, leader);
    });
}

int lp_vehicle_follower(const char* veh, double range, int* found, const char** follower, double* gap) {
    return guarded("Vehicle.getFollower", [&] {
        const std::pair<std::string, double> res = api::Vehicle::getFollower(veh, range);
        *found = res.first.empty() ? 0 : 1;
        *gap = res.second;
        put_string(res.first, follower);
    });
}

int lp_vehicle_state(const char* veh, double* speed, int* route_index, int* on_junction, double* lane_pos,
                     double* fuel_mg_per_s) {
    return guarded("Vehicle state", [&] {
        *speed = api::Vehicle::getSpeed(veh);
        *route_index = api::Vehicle::getRouteIndex(veh);
        const std::string road = api::Vehicle::getRoadID(veh);
        *on_junction = (!road.empty() && road[0] == ':') ? 1 : 0;
        *lane_pos = api::Vehicle::getLanePosition(veh);
        *fuel_mg_per_s = api::Vehicle::getFuelConsumption(veh);
    });
}

int lp_vehicle_leader_state(const char* veh, double range, int* found, const char** leader, double* gap,
                            double* min_gap, double* leader_speed) {
    return guarded("Vehicle.getLeader", [&] {
        const std::pair<std::string, double> res = api::Vehicle::getLeader(veh, range);
        *found = res.first.empty() ? 0 : 1;
        *gap = res.second;
        if (*found) {
            *min_gap = api::Vehicle::getMinGap(veh);
            *leader_speed = api::Vehicle::getSpeed(res.first);
        }
        put_string(res.first, leader);
    });
}

int lp_vehicle_follower_gap(const char* veh, double range, int* found, double* gap, double* follower_min_gap) {
    return guarded("Vehicle.getFollower", [&] {
        const std::pair<std::string, double> res = api::Vehicle::getFollower(veh, range);
        *found = res.first.empty() ? 0 : 1;
        *gap = res.second;
        if (*found) *follower_min_gap = api::Vehicle::getMinGap(res.first);
    });
}

int lp_vehicle_set_speed(const char* veh, double speed) {
    return guarded("Vehicle.setSpeed", [&] { api::Vehicle::setSpeed(veh, speed); });
}

int lp_vehicle_set_speed_mode(const char* veh, int mode) {
    return guarded("Vehicle.setSpeedMode", [&] { api::Vehicle::setSpeedMode(veh, mode); });
}

int lp_vehicle_set_lane_change_mode(const char* veh, int mode) {
    return guarded("Vehicle.setLaneChangeMode", [&] { api::Vehicle::setLaneChangeMode(veh, mode); });
}

int lp_vehicle_lane_state(const char* veh, int* lane_index, int* route_index, double* lane_pos) {
    return guarded("Vehicle lane state", [&] {
        *lane_index = api::Vehicle::getLaneIndex(veh);
        *route_index = api::Vehicle::getRouteIndex(veh);
        *lane_pos = api::Vehicle::getLanePosition(veh);
    });
}

int lp_vehicle_change_lane(const char* veh, int lane_index, double duration) {
    return guarded("Vehicle.changeLane", [&] { api::Vehicle::changeLane(veh, lane_index, duration); });
}

int lp_vehicle_side_leader(const char* veh, int left, int* found, const char** leader) {
    return guarded("Vehicle.getNeighbors", [&] {
        // Bit 0: the right lane (0: the left one), bit 1: leaders (0: followers).
        const auto all = api::Vehicle::getNeighbors(veh, (left ? 0 : 1) | 2);
        const std::pair<std::string, double>* nearest = nullptr;
        for (const auto& n : all) {
            if (nearest == nullptr || n.second < nearest->second) nearest = &n;
        }
        *found = nearest == nullptr ? 0 : 1;
        put_string(nearest == nullptr ? std::string() : nearest->first, leader);
    });
}

int lp_vehicle_set_speed_factor(const char* veh, double factor) {
    return guarded("Vehicle.setSpeedFactor", [&] { api::Vehicle::setSpeedFactor(veh, factor); });
}

int lp_vehicle_set_parameter(const char* veh, const char* key, const char* value) {
    return guarded("Vehicle.setParameter", [&] { api::Vehicle::setParameter(veh, key, value); });
}

int lp_lane_max_speed(const char* lane, double* out) {
    return guarded("Lane.getMaxSpeed", [&] { *out = api::Lane::getMaxSpeed(lane); });
}

int lp_lane_length(const char* lane, double* out) {
    return guarded("Lane.getLength", [&] { *out = api::Lane::getLength(lane); });
}

int lp_lane_shape(const char* lane, const double** xyz, size_t* n_points) {
    return guarded("Lane.getShape", [&] {
        const std::vector<libsumo::TraCIPosition> pts = api::Lane::getShape(lane).value;
        doubles_out.clear();
        doubles_out.reserve(3 * pts.size());
#ifdef LP_USE_TRACI
        // TraCI transmits lane shapes in 2D; recover z at each point's lane position with convert3D.
        const std::string edge = api::Lane::getEdgeID(lane);
        const std::string id(lane);
        const int index = std::stoi(id.substr(id.rfind('_') + 1));
        double along = 0.0, total = 0.0;
        for (size_t i = 1; i < pts.size(); ++i) total += std::hypot(pts[i].x - pts[i - 1].x, pts[i].y - pts[i - 1].y);
        const double scale = total > 0.0 ? api::Lane::getLength(lane) / total : 1.0;
        for (size_t i = 0; i < pts.size(); ++i) {
            if (i > 0) along += std::hypot(pts[i].x - pts[i - 1].x, pts[i].y - pts[i - 1].y);
            const double pos = std::min(along * scale, api::Lane::getLength(lane));
            const libsumo::TraCIPosition p3 = api::Simulation::convert3D(edge, pos, index);
            doubles_out.push_back(pts[i].x);
            doubles_out.push_back(pts[i].y);
            doubles_out.push_back(p3.z);
        }
#else
        for (const auto& p : pts) {
            doubles_out.push_back(p.x);
            doubles_out.push_back(p.y);
            doubles_out.push_back(p.z == libsumo::INVALID_DOUBLE_VALUE ? 0.0 : p.z);
        }
#endif
        *xyz = doubles_out.data();
        *n_points = pts.size();
    });
}

}  // extern "C"
