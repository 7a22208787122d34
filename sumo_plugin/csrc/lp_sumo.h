/* C shim over the libsumo (or libtraci) C++ API for leadpredict-sumo.
 *
 * Every function returns LP_OK (0) or LP_ERROR; after LP_ERROR, lp_last_error() gives the message of the
 * C++ exception that was caught (thread-local). Strings and arrays handed out through `out` pointers live
 * in thread-local buffers that stay valid until the next call of a shim function on the same thread.
 * String lists are returned as `count` NUL-terminated strings packed back to back. */
#ifndef LP_SUMO_H
#define LP_SUMO_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define LP_OK 0
#define LP_ERROR 1

/* The message of the last error on this thread ("" if none). */
const char* lp_last_error(void);

/* 1 when built against libsumo (in-process), 0 for libtraci (socket). */
int lp_is_libsumo(void);

/* Starts a simulation with SUMO command-line options (`args`, without the program name). With libtraci,
 * `binary` (e.g. "sumo" or "sumo-gui", with path) is started as a server; libsumo ignores it. */
int lp_simulation_start(const char* binary, const char* const* args, size_t n_args);
int lp_simulation_step(double target_time);
int lp_simulation_close(void);
int lp_simulation_time(double* out);
int lp_simulation_delta_t(double* out);
int lp_simulation_min_expected(int* out);
int lp_simulation_departed(const char** out, size_t* count);
int lp_simulation_arrived(const char** out, size_t* count);
int lp_simulation_colliding(const char** out, size_t* count);
int lp_simulation_distance_road(const char* edge1, double pos1, const char* edge2, double pos2, double* out);

int lp_vehicletype_ids(const char** out, size_t* count);
int lp_vehicle_ids(const char** out, size_t* count);
int lp_vehicle_type(const char* veh, const char** out);
int lp_vehicle_speed(const char* veh, double* out);
int lp_vehicle_lane_position(const char* veh, double* out);
int lp_vehicle_road_id(const char* veh, const char** out);
int lp_vehicle_lane_id(const char* veh, const char** out);
int lp_vehicle_route_index(const char* veh, int* out);
int lp_vehicle_route(const char* veh, const char** out, size_t* count);
/* Front-bumper position x, y, z [m]. */
int lp_vehicle_position3d(const char* veh, double* x, double* y, double* z);
int lp_vehicle_slope_deg(const char* veh, double* out);
int lp_vehicle_length(const char* veh, double* out);
int lp_vehicle_min_gap(const char* veh, double* out);
int lp_vehicle_distance(const char* veh, double* out);
int lp_vehicle_fuel_mg_per_s(const char* veh, double* out);
/* Leader within `range` m: *found = 0 when none; else its id and the bumper-to-bumper gap minus the
 * ego's minGap, as SUMO reports it. */
int lp_vehicle_leader(const char* veh, double range, int* found, const char** leader, double* gap);
/* Follower within `range` m: *found = 0 when none; else its id and the bumper-to-bumper gap minus
 * the follower's minGap, as SUMO's getFollower reports it. */
int lp_vehicle_follower(const char* veh, double range, int* found, const char** follower, double* gap);
/* What the co-simulation reads of a controlled vehicle every step, in one call (one vehicle look-up
 * instead of five): speed [m/s], route index, whether it is on an internal junction lane (road id
 * starting with ':'), lane position [m], SUMO's fuel rate [mg/s]. */
int lp_vehicle_state(const char* veh, double* speed, int* route_index, int* on_junction, double* lane_pos,
                     double* fuel_mg_per_s);
/* lp_vehicle_leader plus, when found, the ego's minGap and the leader's speed [m/s]. */
int lp_vehicle_leader_state(const char* veh, double range, int* found, const char** leader, double* gap,
                            double* min_gap, double* leader_speed);
/* lp_vehicle_follower without the id, plus, when found, the follower's minGap. */
int lp_vehicle_follower_gap(const char* veh, double range, int* found, double* gap, double* follower_min_gap);
int lp_vehicle_set_speed(const char* veh, double speed);
int lp_vehicle_set_speed_mode(const char* veh, int mode);
int lp_vehicle_set_lane_change_mode(const char* veh, int mode);
/* Lane index (0 = rightmost) and, in one call, the route index and lane position [m]. */
int lp_vehicle_lane_state(const char* veh, int* lane_index, int* route_index, double* lane_pos);
/* Asks SUMO to change to lane `lane_index` within `duration` s (the lane-change mode decides how safe). */
int lp_vehicle_change_lane(const char* veh, int lane_index, double duration);
/* The nearest vehicle ahead in the lane to the left (`left` = 1) or right (0): *found = 0 when none;
 * else its id (SUMO's getNeighbors with the leaders bit). */
int lp_vehicle_side_leader(const char* veh, int left, int* found, const char** leader);
int lp_vehicle_set_speed_factor(const char* veh, double factor);
/* A vehicle parameter, e.g. "laneChangeModel.lcSpeedGain". */
int lp_vehicle_set_parameter(const char* veh, const char* key, const char* value);
int lp_lane_max_speed(const char* lane, double* out);

int lp_lane_length(const char* lane, double* out);
/* Lane shape as x, y, z triples (`*n_points` points; z is 0 when the network has none). */
int lp_lane_shape(const char* lane, const double** xyz, size_t* n_points);

#ifdef __cplusplus
}
#endif

#endif
