//! Safe wrapper over the C shim: one [`Sumo`] handle owns the (single, process-wide) simulation.
//!
//! libsumo runs one simulation per process and is not thread-safe, so a handle can only be created
//! while no other exists, and it is neither `Send` nor `Sync`.

use std::ffi::{c_char, CStr, CString};
use std::marker::PhantomData;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use thiserror::Error;

use crate::ffi;

#[derive(Debug, Error)]
pub enum SumoError {
    #[error("a SUMO simulation is already running in this process (libsumo allows one at a time)")]
    AlreadyRunning,
    #[error("{0}")]
    Sumo(String),
    #[error("id or argument {0:?} contains a NUL byte")]
    Nul(String),
}

pub type Result<T> = std::result::Result<T, SumoError>;

static ACTIVE: AtomicBool = AtomicBool::new(false);

fn check(status: i32) -> Result<()> {
    if status == ffi::LP_OK as i32 {
        return Ok(());
    }
    // SAFETY: lp_last_error returns a valid NUL-terminated thread-local string.
    let msg = unsafe { CStr::from_ptr(ffi::lp_last_error()) }
        .to_string_lossy()
        .into_owned();
    Err(SumoError::Sumo(msg))
}

fn c(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| SumoError::Nul(s.to_string()))
}

/// Copies a NUL-terminated shim string.
///
/// # Safety
/// `p` must point to a valid NUL-terminated string.
unsafe fn owned(p: *const c_char) -> String {
    CStr::from_ptr(p).to_string_lossy().into_owned()
}

/// Copies `count` packed NUL-terminated strings.
///
/// # Safety
/// `p` must point to `count` NUL-terminated strings stored back to back.
unsafe fn owned_list(mut p: *const c_char, count: usize) -> Vec<String> {
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let s = CStr::from_ptr(p);
        p = p.add(s.to_bytes().len() + 1);
        out.push(s.to_string_lossy().into_owned());
    }
    out
}

/// A vehicle ahead as SUMO reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Leader {
    pub id: String,
    /// Bumper-to-bumper gap [m] (SUMO's getLeader distance plus the ego's minGap).
    pub gap_m: f64,
    /// Its speed [m/s].
    pub speed_mps: f64,
}

/// What the co-simulation reads of a controlled vehicle every step ([`Sumo::state`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    pub speed_mps: f64,
    pub route_index: i32,
    /// On an internal junction lane (SUMO's road id starts with ':').
    pub on_junction: bool,
    pub lane_position_m: f64,
    /// SUMO's emission-model fuel rate [mg/s].
    pub fuel_mg_per_s: f64,
}

/// SUMO's installation directory found at build time.
pub fn sumo_home() -> PathBuf {
    std::env::var_os("SUMO_HOME")
        .map(PathBuf::from)
        .filter(|p| p.join("bin").is_dir())
        .unwrap_or_else(|| PathBuf::from(env!("LEADPREDICT_SUMO_HOME")))
}

/// Whether this build runs SUMO in-process (libsumo) rather than over TraCI.
pub fn is_libsumo() -> bool {
    // SAFETY: no arguments, no state.
    unsafe { ffi::lp_is_libsumo() != 0 }
}

/// The running simulation.
pub struct Sumo {
    _single_thread: PhantomData<*const ()>,
}

macro_rules! getter {
    ($(#[$doc:meta])* $name:ident, $ffi:ident, $t:ty) => {
        $(#[$doc])*
        pub fn $name(&self, veh: &str) -> Result<$t> {
            let id = c(veh)?;
            let mut out: $t = Default::default();
            // SAFETY: valid C string and out pointer.
            check(unsafe { ffi::$ffi(id.as_ptr(), &mut out) })?;
            Ok(out)
        }
    };
}

macro_rules! string_getter {
    ($(#[$doc:meta])* $name:ident, $ffi:ident) => {
        $(#[$doc])*
        pub fn $name(&self, veh: &str) -> Result<String> {
            let id = c(veh)?;
            let mut out: *const c_char = std::ptr::null();
            // SAFETY: valid C string; the shim sets `out` to its thread-local buffer on success.
            check(unsafe { ffi::$ffi(id.as_ptr(), &mut out) })?;
            Ok(unsafe { owned(out) })
        }
    };
}

macro_rules! list_getter {
    ($(#[$doc:meta])* $name:ident, $ffi:ident) => {
        $(#[$doc])*
        pub fn $name(&self) -> Result<Vec<String>> {
            let mut out: *const c_char = std::ptr::null();
            let mut n = 0usize;
            // SAFETY: the shim sets `out` to `n` packed strings on success.
            check(unsafe { ffi::$ffi(&mut out, &mut n) })?;
            Ok(unsafe { owned_list(out, n) })
        }
    };
}

impl Sumo {
    /// Starts SUMO with command-line options (e.g. `["-c", "x.sumocfg"]`). Over TraCI, the binary is
    /// `$LEADPREDICT_SUMO_BINARY` (e.g. sumo-gui) or SUMO_HOME/bin/sumo.
    pub fn start<S: AsRef<str>>(args: &[S]) -> Result<Sumo> {
        if ACTIVE.swap(true, Ordering::SeqCst) {
            return Err(SumoError::AlreadyRunning);
        }
        let started = (|| {
            let cargs: Vec<CString> = args.iter().map(|a| c(a.as_ref())).collect::<Result<_>>()?;
            let ptrs: Vec<*const c_char> = cargs.iter().map(|a| a.as_ptr()).collect();
            let binary = std::env::var("LEADPREDICT_SUMO_BINARY")
                .unwrap_or_else(|_| sumo_home().join("bin/sumo").to_string_lossy().into_owned());
            let binary = c(&binary)?;
            // SAFETY: pointers stay valid for the call.
            check(unsafe { ffi::lp_simulation_start(binary.as_ptr(), ptrs.as_ptr(), ptrs.len()) })
        })();
        match started {
            Ok(()) => Ok(Sumo {
                _single_thread: PhantomData,
            }),
            Err(e) => {
                ACTIVE.store(false, Ordering::SeqCst);
                Err(e)
            }
        }
    }

    /// Advances one simulation step.
    pub fn step(&mut self) -> Result<()> {
        // SAFETY: plain call.
        check(unsafe { ffi::lp_simulation_step(0.0) })
    }

    pub fn time(&self) -> Result<f64> {
        let mut t = 0.0;
        // SAFETY: valid out pointer.
        check(unsafe { ffi::lp_simulation_time(&mut t) })?;
        Ok(t)
    }

    pub fn delta_t(&self) -> Result<f64> {
        let mut t = 0.0;
        // SAFETY: valid out pointer.
        check(unsafe { ffi::lp_simulation_delta_t(&mut t) })?;
        Ok(t)
    }

    /// Vehicles still running or waiting to be inserted.
    pub fn min_expected(&self) -> Result<i32> {
        let mut n = 0;
        // SAFETY: valid out pointer.
        check(unsafe { ffi::lp_simulation_min_expected(&mut n) })?;
        Ok(n)
    }

    list_getter!(
        /// Vehicles inserted in the last step.
        departed, lp_simulation_departed);
    list_getter!(
        /// Vehicles that left the network in the last step.
        arrived, lp_simulation_arrived);
    list_getter!(
        /// Vehicles involved in a collision in the last step.
        colliding, lp_simulation_colliding);
    list_getter!(
        /// All vehicle type ids.
        vehicle_type_ids, lp_vehicletype_ids);
    list_getter!(
        /// All vehicles in the network.
        vehicle_ids, lp_vehicle_ids);

    /// Driving distance from (edge1, pos1) to (edge2, pos2) [m].
    pub fn distance_road(&self, edge1: &str, pos1: f64, edge2: &str, pos2: f64) -> Result<f64> {
        let (a, b) = (c(edge1)?, c(edge2)?);
        let mut d = 0.0;
        // SAFETY: valid C strings and out pointer.
        check(unsafe {
            ffi::lp_simulation_distance_road(a.as_ptr(), pos1, b.as_ptr(), pos2, &mut d)
        })?;
        Ok(d)
    }

    string_getter!(vehicle_type, lp_vehicle_type);
    string_getter!(road_id, lp_vehicle_road_id);
    string_getter!(lane_id, lp_vehicle_lane_id);
    getter!(speed, lp_vehicle_speed, f64);
    getter!(lane_position, lp_vehicle_lane_position, f64);
    getter!(route_index, lp_vehicle_route_index, i32);
    getter!(
        /// Road slope under the vehicle [degrees].
        slope_deg, lp_vehicle_slope_deg, f64);
    getter!(length, lp_vehicle_length, f64);
    getter!(min_gap, lp_vehicle_min_gap, f64);
    getter!(
        /// Odometer since departure [m].
        distance, lp_vehicle_distance, f64);
    getter!(
        /// SUMO's emission-model fuel rate [mg/s].
        fuel_mg_per_s, lp_vehicle_fuel_mg_per_s, f64);

    /// Front-bumper position (x, y, z) [m].
    pub fn position3d(&self, veh: &str) -> Result<[f64; 3]> {
        let id = c(veh)?;
        let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
        // SAFETY: valid C string and out pointers.
        check(unsafe { ffi::lp_vehicle_position3d(id.as_ptr(), &mut x, &mut y, &mut z) })?;
        Ok([x, y, z])
    }

    pub fn route(&self, veh: &str) -> Result<Vec<String>> {
        let id = c(veh)?;
        let mut out: *const c_char = std::ptr::null();
        let mut n = 0usize;
        // SAFETY: see list_getter.
        check(unsafe { ffi::lp_vehicle_route(id.as_ptr(), &mut out, &mut n) })?;
        Ok(unsafe { owned_list(out, n) })
    }

    /// Speed, route position and fuel rate of `veh` in one call: the per-step reads of a
    /// controlled truck, one vehicle look-up in SUMO and no strings copied (the road id is only
    /// needed for whether it is a junction's).
    pub fn state(&self, veh: &str) -> Result<VehicleState> {
        let id = c(veh)?;
        let (mut speed, mut index, mut junction, mut pos, mut fuel) = (0.0, 0, 0, 0.0, 0.0);
        // SAFETY: valid C string and out pointers.
        check(unsafe {
            ffi::lp_vehicle_state(
                id.as_ptr(),
                &mut speed,
                &mut index,
                &mut junction,
                &mut pos,
                &mut fuel,
            )
        })?;
        Ok(VehicleState {
            speed_mps: speed,
            route_index: index,
            on_junction: junction != 0,
            lane_position_m: pos,
            fuel_mg_per_s: fuel,
        })
    }

    /// The vehicle ahead within `range_m`, with the bumper-to-bumper gap and its speed (one call).
    /// SUMO's `getLeader` may return one farther than the distance asked for (it looks to the
    /// end of the lanes it scans); that one is not within range and is not returned.
    pub fn leader(&self, veh: &str, range_m: f64) -> Result<Option<Leader>> {
        let id = c(veh)?;
        let (mut found, mut out, mut gap) = (0, std::ptr::null(), 0.0);
        let (mut min_gap, mut speed) = (0.0, 0.0);
        // SAFETY: valid pointers; `out` points into the shim's buffer on success.
        check(unsafe {
            ffi::lp_vehicle_leader_state(
                id.as_ptr(),
                range_m,
                &mut found,
                &mut out,
                &mut gap,
                &mut min_gap,
                &mut speed,
            )
        })?;
        if found == 0 {
            return Ok(None);
        }
        let gap_m = gap + min_gap;
        Ok((gap_m <= range_m).then(|| Leader {
            id: unsafe { owned(out) },
            gap_m,
            speed_mps: speed,
        }))
    }

    /// The bumper-to-bumper gap to the vehicle behind within `range_m` (SUMO's getFollower
    /// distance plus the follower's minGap), in one call and without its id.
    pub fn follower_gap(&self, veh: &str, range_m: f64) -> Result<Option<f64>> {
        let id = c(veh)?;
        let (mut found, mut gap, mut min_gap) = (0, 0.0, 0.0);
        // SAFETY: valid C string and out pointers.
        check(unsafe {
            ffi::lp_vehicle_follower_gap(id.as_ptr(), range_m, &mut found, &mut gap, &mut min_gap)
        })?;
        let gap_m = gap + min_gap;
        Ok((found != 0 && (0.0..=range_m).contains(&gap_m)).then_some(gap_m))
    }

    /// The vehicle behind within `range_m`, with the bumper-to-bumper gap (SUMO's getFollower
    /// distance plus the follower's minGap).
    pub fn follower(&self, veh: &str, range_m: f64) -> Result<Option<Leader>> {
        let Some((follower, gap)) = self.neighbour(veh, range_m, ffi::lp_vehicle_follower)? else {
            return Ok(None);
        };
        let gap_m = gap + self.min_gap(&follower)?;
        let speed_mps = self.speed(&follower)?;
        Ok((0.0..=range_m).contains(&gap_m).then_some(Leader {
            id: follower,
            gap_m,
            speed_mps,
        }))
    }

    /// The id and SUMO's distance of the neighbour `shim` (leader or follower query) reports.
    fn neighbour(
        &self,
        veh: &str,
        range_m: f64,
        shim: unsafe extern "C" fn(
            *const c_char,
            f64,
            *mut i32,
            *mut *const c_char,
            *mut f64,
        ) -> i32,
    ) -> Result<Option<(String, f64)>> {
        let id = c(veh)?;
        let mut found = 0;
        let mut out: *const c_char = std::ptr::null();
        let mut gap = 0.0;
        // SAFETY: valid pointers; `out` points into the shim's buffer on success.
        check(unsafe { shim(id.as_ptr(), range_m, &mut found, &mut out, &mut gap) })?;
        Ok((found != 0).then(|| (unsafe { owned(out) }, gap)))
    }

    pub fn set_speed(&mut self, veh: &str, speed: f64) -> Result<()> {
        let id = c(veh)?;
        // SAFETY: valid C string.
        check(unsafe { ffi::lp_vehicle_set_speed(id.as_ptr(), speed) })
    }

    pub fn set_speed_mode(&mut self, veh: &str, mode: i32) -> Result<()> {
        let id = c(veh)?;
        // SAFETY: valid C string.
        check(unsafe { ffi::lp_vehicle_set_speed_mode(id.as_ptr(), mode) })
    }

    pub fn set_lane_change_mode(&mut self, veh: &str, mode: i32) -> Result<()> {
        let id = c(veh)?;
        // SAFETY: valid C string.
        check(unsafe { ffi::lp_vehicle_set_lane_change_mode(id.as_ptr(), mode) })
    }

    /// Lane index (0: rightmost), route index and lane position [m] of `veh`, in one call.
    pub fn lane_state(&self, veh: &str) -> Result<(i32, i32, f64)> {
        let id = c(veh)?;
        let (mut lane, mut index, mut pos) = (0, 0, 0.0);
        // SAFETY: valid C string and out pointers.
        check(unsafe { ffi::lp_vehicle_lane_state(id.as_ptr(), &mut lane, &mut index, &mut pos) })?;
        Ok((lane, index, pos))
    }

    /// Asks SUMO to move `veh` to lane `lane_index` within `duration_s` (its lane-change mode
    /// says whether it may force the change or waits for a safe gap).
    pub fn change_lane(&mut self, veh: &str, lane_index: i32, duration_s: f64) -> Result<()> {
        let id = c(veh)?;
        // SAFETY: valid C string.
        check(unsafe { ffi::lp_vehicle_change_lane(id.as_ptr(), lane_index, duration_s) })
    }

    /// The id of the nearest vehicle ahead in the lane to the left (`left`) or right of `veh`.
    pub fn side_leader(&self, veh: &str, left: bool) -> Result<Option<String>> {
        let id = c(veh)?;
        let (mut found, mut out) = (0, std::ptr::null());
        // SAFETY: valid pointers; `out` points into the shim's buffer on success.
        check(unsafe {
            ffi::lp_vehicle_side_leader(id.as_ptr(), i32::from(left), &mut found, &mut out)
        })?;
        Ok((found != 0).then(|| unsafe { owned(out) }))
    }

    pub fn set_speed_factor(&mut self, veh: &str, factor: f64) -> Result<()> {
        let id = c(veh)?;
        // SAFETY: valid C string.
        check(unsafe { ffi::lp_vehicle_set_speed_factor(id.as_ptr(), factor) })
    }

    /// Sets a vehicle parameter (e.g. `laneChangeModel.lcSpeedGain`).
    pub fn set_parameter(&mut self, veh: &str, key: &str, value: &str) -> Result<()> {
        let (id, k, v) = (c(veh)?, c(key)?, c(value)?);
        // SAFETY: valid C strings.
        check(unsafe { ffi::lp_vehicle_set_parameter(id.as_ptr(), k.as_ptr(), v.as_ptr()) })
    }

    /// The lane's speed limit [m/s].
    pub fn lane_max_speed(&self, lane: &str) -> Result<f64> {
        let id = c(lane)?;
        let mut out = 0.0;
        // SAFETY: valid pointers.
        check(unsafe { ffi::lp_lane_max_speed(id.as_ptr(), &mut out) })?;
        Ok(out)
    }

    pub fn lane_length(&self, lane: &str) -> Result<f64> {
        let id = c(lane)?;
        let mut out = 0.0;
        // SAFETY: valid pointers.
        check(unsafe { ffi::lp_lane_length(id.as_ptr(), &mut out) })?;
        Ok(out)
    }

    /// Lane shape points (x, y, z) [m].
    pub fn lane_shape(&self, lane: &str) -> Result<Vec<[f64; 3]>> {
        let id = c(lane)?;
        let mut xyz: *const f64 = std::ptr::null();
        let mut n = 0usize;
        // SAFETY: on success `xyz` points to 3 n doubles in the shim's buffer.
        check(unsafe { ffi::lp_lane_shape(id.as_ptr(), &mut xyz, &mut n) })?;
        let flat = unsafe { std::slice::from_raw_parts(xyz, 3 * n) };
        Ok(flat.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
    }

    /// Ends the simulation (also done on drop).
    pub fn close(self) -> Result<()> {
        let r = Self::close_inner();
        std::mem::forget(self);
        r
    }

    fn close_inner() -> Result<()> {
        // SAFETY: plain call.
        let r = check(unsafe { ffi::lp_simulation_close() });
        ACTIVE.store(false, Ordering::SeqCst);
        r
    }
}

impl Drop for Sumo {
    fn drop(&mut self) {
        let _ = Self::close_inner();
    }
}
