//! `leadpredict-sumo bench`: many controlled trucks on the 108 km long-haul network among cars.
//!
//! Writes a route file (platoons of 2-4 trucks: a CC or LACC leader and predictor + MPC followers,
//! plus SUMO's car and truck flows), a .sumocfg and the scenario TOML into an output directory,
//! runs it with [`Runner`] and reports where the wall time went.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::plugin::{RunError, RunSummary, Runner};

/// Platoon sizes, cycled: 3 trucks on average.
const PLATOON_SIZES: [usize; 3] = [3, 2, 4];
/// Departure headway inside a platoon [s] (as in the committed scenarios: 49 m at 80 km/h, about
/// the ACC's 1.5-2 s time gap, so the followers start near their desired gap).
const MEMBER_HEADWAY_S: f64 = 2.2;

/// SUMO step of the benchmark [s]: the radar rate of the thesis (0.5 s samples) and half of
/// SUMO's own default step; the committed test scenarios step at 0.1 s.
pub const DEFAULT_STEP_LENGTH_S: f64 = 0.5;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchSpec {
    pub trucks: usize,
    pub hours: f64,
    /// Time between platoon departures [s].
    pub platoon_spacing_s: f64,
    pub cars_per_hour: u32,
    pub sumo_trucks_per_hour: u32,
    /// Predictor of the MPC followers.
    pub predictor: String,
    /// SUMO's step length and the controllers' period [s].
    pub step_length_s: f64,
    /// Latency of the followers' regular QP solves [s] (`mpc.solve_latency_s`); they run
    /// while SUMO steps. None: one step. 0: each solve within its control step, nothing overlaps.
    pub solve_latency_s: Option<f64>,
    /// Longest time between the followers' QP solves with event-triggered re-planning [s]
    /// (`mpc.replan_max_interval_s`; 0: a solve every `solve_interval_s`).
    pub replan_max_interval_s: f64,
    /// Directory with longhaul108.net.xml, .rou.xml (its vTypes are reused) and .sumocfg.
    pub scenarios: PathBuf,
    pub seed: u64,
}

impl BenchSpec {
    pub fn new(trucks: usize, hours: f64) -> BenchSpec {
        BenchSpec {
            trucks,
            hours,
            platoon_spacing_s: 12.0,
            cars_per_hour: 900,
            sumo_trucks_per_hour: 90,
            predictor: "auto".into(),
            step_length_s: DEFAULT_STEP_LENGTH_S,
            solve_latency_s: None,
            replan_max_interval_s: 0.0,
            scenarios: Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/sumo"),
            seed: 1,
        }
    }

    fn end_s(&self) -> f64 {
        self.hours * 3600.0
    }

    pub fn solve_latency_s(&self) -> f64 {
        self.solve_latency_s.unwrap_or(self.step_length_s)
    }
}

fn read(path: &Path) -> Result<String, RunError> {
    std::fs::read_to_string(path).map_err(|source| RunError::Output {
        file: path.to_path_buf(),
        source,
    })
}

fn write(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|source| RunError::Output {
        file: path.to_path_buf(),
        source,
    })
}

/// The `<vType .../>` elements of a route file, verbatim (one source for the vehicle types).
fn vtypes(routes: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = routes;
    while let Some(start) = rest.find("<vType") {
        let Some(len) = rest[start..].find("/>") else {
            break;
        };
        out.push(&rest[start..start + len + 2]);
        rest = &rest[start + len + 2..];
    }
    out
}

/// The route file: platoons departing every `platoon_spacing_s`, car and SUMO-truck flows.
pub fn route_file(spec: &BenchSpec, template: &str, edges: &str) -> Result<String, String> {
    let types = vtypes(template);
    for needed in [
        "truck_lead_cc",
        "truck_lead_lacc",
        "truck_follower",
        "car",
        "truck_sumo",
    ] {
        if !types
            .iter()
            .any(|t| t.contains(&format!("id=\"{needed}\"")))
        {
            return Err(format!("the template routes define no vType `{needed}`"));
        }
    }
    let end = spec.end_s();
    // (depart, xml), sorted by departure as SUMO wants.
    let mut entries: Vec<(f64, String)> = Vec::new();
    let (mut placed, mut platoon) = (0usize, 0usize);
    while placed < spec.trucks {
        let size = PLATOON_SIZES[platoon % PLATOON_SIZES.len()].min(spec.trucks - placed);
        let depart0 = platoon as f64 * spec.platoon_spacing_s;
        for k in 0..size {
            let vtype = match (k, platoon % 2) {
                (0, 0) => "truck_lead_cc",
                (0, _) => "truck_lead_lacc",
                _ => "truck_follower",
            };
            let depart = depart0 + k as f64 * MEMBER_HEADWAY_S;
            entries.push((
                depart,
                format!(
                    "    <vehicle id=\"p{platoon}_{k}\" type=\"{vtype}\" route=\"highway\" depart=\"{depart:.1}\" \
                     departLane=\"0\" departSpeed=\"22.2\"/>"
                ),
            ));
        }
        placed += size;
        platoon += 1;
    }
    entries.push((
        0.0,
        format!(
            "    <flow id=\"cars\" type=\"car\" route=\"highway\" begin=\"0\" end=\"{end:.0}\" vehsPerHour=\"{}\" \
             departLane=\"random\" departSpeed=\"desired\"/>",
            spec.cars_per_hour
        ),
    ));
    if spec.sumo_trucks_per_hour > 0 {
        entries.push((
            30.0,
            format!(
                "    <flow id=\"trucks\" type=\"truck_sumo\" route=\"highway\" begin=\"30\" end=\"{end:.0}\" \
                 vehsPerHour=\"{}\" departLane=\"0\" departSpeed=\"desired\"/>",
                spec.sumo_trucks_per_hour
            ),
        ));
    }
    entries.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut xml = String::from("<routes>\n    <!-- Generated by `leadpredict-sumo bench`. -->\n");
    for t in types {
        let _ = writeln!(xml, "    {t}");
    }
    let _ = writeln!(xml, "    <route id=\"highway\" edges=\"{edges}\"/>");
    for (_, e) in entries {
        xml.push_str(&e);
        xml.push('\n');
    }
    xml.push_str("</routes>\n");
    Ok(xml)
}

/// `xml` with the value of its one `<tag value="..."/>` element replaced.
fn set_value(xml: &str, tag: &str, value: &str) -> Result<String, String> {
    let open = format!("<{tag} value=\"");
    let at = xml
        .find(&open)
        .ok_or_else(|| format!("no <{tag} value=...> element"))?;
    let len = xml[at..]
        .find("/>")
        .ok_or_else(|| format!("<{tag} value=...> is not closed"))?;
    Ok(format!("{}{open}{value}\"{}", &xml[..at], &xml[at + len..]))
}

/// The `edges` of the `highway` route in a route file.
fn highway_edges(routes: &str) -> Option<&str> {
    let at = routes.find("<route id=\"highway\"")?;
    let rest = &routes[at..];
    let start = rest.find("edges=\"")? + "edges=\"".len();
    let len = rest[start..].find('"')?;
    Some(&rest[start..start + len])
}

/// Writes bench.rou.xml, bench.sumocfg and bench.toml into `out` and returns the scenario.
pub fn prepare(spec: &BenchSpec, out: &Path) -> Result<Config, RunError> {
    if !(spec.step_length_s.is_finite() && spec.step_length_s > 0.0 && spec.step_length_s <= 1.0) {
        return Err(RunError::Setup(format!(
            "bench step length must be in (0, 1] s (the MPC solves every second), got {} s",
            spec.step_length_s
        )));
    }
    if spec.trucks == 0 || !(spec.hours.is_finite() && spec.hours > 0.0) {
        return Err(RunError::Setup(format!(
            "bench needs at least one truck and a positive duration (got {} trucks, {} h)",
            spec.trucks, spec.hours
        )));
    }
    std::fs::create_dir_all(out).map_err(|source| RunError::Output {
        file: out.to_path_buf(),
        source,
    })?;
    let scenarios = spec
        .scenarios
        .canonicalize()
        .map_err(|source| RunError::Output {
            file: spec.scenarios.clone(),
            source,
        })?;
    let template_path = scenarios.join("longhaul108.rou.xml");
    let template = read(&template_path)?;
    let edges = highway_edges(&template).ok_or_else(|| {
        RunError::Setup(format!(
            "{}: no <route id=\"highway\" edges=...>",
            template_path.display()
        ))
    })?;
    let routes = route_file(spec, &template, edges)
        .map_err(|e| RunError::Setup(format!("{}: {e}", template_path.display())))?;
    write(&out.join("bench.rou.xml"), &routes)?;

    // The committed .sumocfg with the network by absolute path, our routes and the end time.
    let cfg_path = scenarios.join("longhaul108.sumocfg");
    let sumocfg = read(&cfg_path)?;
    let net = scenarios.join("longhaul108.net.xml");
    let replaced = sumocfg
        .replace(
            "value=\"longhaul108.net.xml\"",
            &format!("value=\"{}\"", net.display()),
        )
        .replace("value=\"longhaul108.rou.xml\"", "value=\"bench.rou.xml\"");
    let replaced = set_value(&replaced, "end", &format!("{:.0}", spec.end_s()))
        .and_then(|x| set_value(&x, "step-length", &format!("{}", spec.step_length_s)))
        .map_err(|e| RunError::Setup(format!("{}: {e}", cfg_path.display())))?;
    if replaced.contains("longhaul108.rou.xml") || !replaced.contains(&*net.to_string_lossy()) {
        return Err(RunError::Setup(format!(
            "{}: unexpected layout (net-file / route-files not found)",
            cfg_path.display()
        )));
    }
    write(&out.join("bench.sumocfg"), &replaced)?;

    let toml = format!(
        "# Generated by `leadpredict-sumo bench`; rerun with `leadpredict-sumo run bench.toml --out DIR`.\n\
         sumocfg = \"bench.sumocfg\"\n\
         truck = \"vecto40t\"\n\
         sumo_driven = [\"car\", \"truck_sumo\"]\n\
         control_period_s = {step}\n\
         radar_range_m = 250\n\
         seed = {seed}\n\
         end_s = {end}\n\
         \n[sensor]\nradar_speed_std = 0.125\nradar_gap_std = 0.1\n\
         \n[types.truck_lead_cc]\ncontroller = \"cc\"\nv_cc_kmh = 80\nv_dhsc_kmh = 84\n\
         \n[types.truck_lead_lacc]\ncontroller = \"lacc\"\nv_cc_kmh = 80\nv_dhsc_kmh = 84\n\
         \n[types.truck_follower]\ncontroller = \"mpc\"\npredictor = \"{predictor}\"\nfree_speed_kmh = 80\n\
         \n[types.truck_follower.mpc]\nsolve_latency_s = {latency}\nreplan_max_interval_s = {replan}\n",
        seed = spec.seed,
        replan = spec.replan_max_interval_s,
        end = spec.end_s(),
        step = spec.step_length_s,
        predictor = spec.predictor,
        latency = spec.solve_latency_s(),
    );
    let toml_path = out.join("bench.toml");
    write(&toml_path, &toml)?;
    Ok(Config::from_file(&toml_path)?)
}

/// Prepares and runs the benchmark; SUMO's collision output goes to `out/collisions.xml`.
pub fn run(spec: &BenchSpec, out: &Path) -> Result<RunSummary, RunError> {
    let cfg = prepare(spec, out)?;
    let mut runner = Runner::new(cfg);
    runner.extra_sumo_args = vec![
        "--collision-output".into(),
        out.join("collisions.xml").to_string_lossy().into_owned(),
    ];
    runner.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEMPLATE: &str = r#"<routes>
    <vType id="truck_lead_cc" length="16.5"/>
    <vType id="truck_lead_lacc"
           length="16.5"/>
    <vType id="truck_follower" length="16.5"/>
    <vType id="truck_sumo" length="16.5"/>
    <vType id="car"/>
    <route id="highway" edges="a b c"/>
    <vehicle id="x" type="car" route="highway" depart="0"/>
</routes>"#;

    #[test]
    fn routes_hold_every_truck_in_platoons_sorted_by_departure() {
        let spec = BenchSpec::new(10, 0.5);
        assert_eq!(highway_edges(TEMPLATE), Some("a b c"));
        let xml = route_file(&spec, TEMPLATE, "a b c").unwrap();
        // 10 trucks = platoons of 3, 2, 4 and the remaining 1.
        let ids: Vec<&str> = xml
            .lines()
            .filter(|l| l.contains("<vehicle "))
            .map(|l| l.split('"').nth(1).unwrap())
            .collect();
        assert_eq!(
            ids,
            ["p0_0", "p0_1", "p0_2", "p1_0", "p1_1", "p2_0", "p2_1", "p2_2", "p2_3", "p3_0"]
        );
        assert_eq!(xml.matches("type=\"truck_follower\"").count(), 6);
        assert_eq!(xml.matches("type=\"truck_lead_lacc\"").count(), 2);
        assert!(xml.contains("end=\"1800\" vehsPerHour=\"900\""));
        // The template's vehicles are not copied, its vTypes are (multi-line ones too).
        assert!(!xml.contains("id=\"x\""));
        assert_eq!(xml.matches("<vType").count(), 5);
        let departs: Vec<f64> = xml
            .lines()
            .filter_map(|l| l.split("depart=\"").nth(1).or(l.split("begin=\"").nth(1)))
            .map(|r| r.split('"').next().unwrap().parse().unwrap())
            .collect();
        assert!(departs.windows(2).all(|w| w[0] <= w[1]), "{departs:?}");
        let missing = TEMPLATE.replace("\"car\"", "\"bus\"");
        let e = route_file(&spec, &missing, "a").unwrap_err();
        assert!(e.contains("`car`"), "{e}");
    }

    #[test]
    fn sumocfg_values_are_replaced_in_place_or_named_when_missing() {
        let cfg = "<time>\n  <end value=\"1200\"/>\n  <step-length value=\"0.1\"/>\n</time>";
        let out = set_value(cfg, "step-length", "0.5").unwrap();
        assert_eq!(
            out,
            "<time>\n  <end value=\"1200\"/>\n  <step-length value=\"0.5\"/>\n</time>"
        );
        let e = set_value("<time/>", "step-length", "0.5").unwrap_err();
        assert!(e.contains("step-length"), "{e}");
        let mut spec = BenchSpec::new(10, 0.5);
        spec.step_length_s = 2.0;
        let dir = tempfile::tempdir().unwrap();
        let e = prepare(&spec, dir.path()).unwrap_err().to_string();
        assert!(e.contains("step length"), "{e}");
        assert!(
            std::fs::read_dir(dir.path()).unwrap().next().is_none(),
            "nothing written"
        );
    }
}
