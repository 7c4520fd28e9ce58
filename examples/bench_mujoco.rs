//! pegrl's contact query against MuJoCo's collision pass, side by side in one process on the
//! same poses (issue 28).
//!
//! `cargo run --release --example bench_mujoco -- LIBMUJOCO MJCF POSES.csv… [--rounds N]`
//!
//! LIBMUJOCO is the `libmujoco.so` of the pip package (python/crosscheck/bench.sh finds it),
//! MJCF the default scene of `pegrl scene --mjcf`, and each POSES.csv a pose set of
//! python/crosscheck/crosscheck.py (`bench-two-point.csv`: bench_inner_cycle's two-point pose
//! at 10°, jittered by µm; `bench-free.csv`: free poses in the hole), whose classes the
//! cross-check has checked in both engines. Each round times every pose of every set once
//! in each engine, one call at a time on this thread: pegrl's [`ContactModel::points`]
//! (one model kept across calls, as the inner cycle keeps it), and MuJoCo's `mj_collision`
//! after an untimed `mj_setState` and `mj_kinematics` (the geoms' poses, which pegrl's
//! query computes inside its timing). The engine that goes first alternates from round to
//! round, so that a change of the machine's load falls on both. It prints the median, p10
//! and p90 of the calls in µs, the ratio of the medians, the range of the rounds' ratios,
//! and the load average before and after (the machine may be shared).

use parry3d_f64::math::{Rot3, Vector};
use pegrl::sim::contact::{ContactConfig, ContactModel};
use pegrl::sim::geometry::{GeometryConfig, PegPose, Scene};
use std::ffi::{CString, c_char, c_int, c_void};
use std::hint::black_box;
use std::time::Instant;

/// mjSTATE_QPOS of MuJoCo's mjtState.
const STATE_QPOS: c_int = 1 << 1;

unsafe extern "C" {
    fn dlopen(filename: *const c_char, flag: c_int) -> *mut c_void;
    fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
}

/// RTLD_NOW.
const RTLD_NOW: c_int = 2;

type LoadXml =
    unsafe extern "C" fn(*const c_char, *const c_void, *mut c_char, c_int) -> *mut c_void;
type MakeData = unsafe extern "C" fn(*const c_void) -> *mut c_void;
type StateSize = unsafe extern "C" fn(*const c_void, c_int) -> c_int;
type SetState = unsafe extern "C" fn(*const c_void, *mut c_void, *const f64, c_int);
type Stage = unsafe extern "C" fn(*const c_void, *mut c_void);

/// The few MuJoCo functions the benchmark calls.
struct MuJoCo {
    model: *mut c_void,
    data: *mut c_void,
    set_state: SetState,
    kinematics: Stage,
    collision: Stage,
}

fn fail(message: String) -> ! {
    eprintln!("bench_mujoco: {message}");
    std::process::exit(1);
}

impl MuJoCo {
    fn load(lib: &str, mjcf: &str) -> Self {
        let c_lib = CString::new(lib).unwrap_or_else(|_| fail(format!("{lib}: a NUL in the path")));
        // SAFETY: dlopen/dlsym are called with NUL-terminated strings; every symbol is cast to
        // the signature MuJoCo's mujoco.h declares for it.
        unsafe {
            let handle = dlopen(c_lib.as_ptr(), RTLD_NOW);
            if handle.is_null() {
                fail(format!("{lib}: cannot be loaded (dlopen)"));
            }
            let sym = |name: &str| {
                let c = CString::new(name).expect("symbol names have no NUL");
                let p = dlsym(handle, c.as_ptr());
                if p.is_null() {
                    fail(format!("{lib}: no symbol {name}"));
                }
                p
            };
            let load_xml: LoadXml = std::mem::transmute(sym("mj_loadXML"));
            let make_data: MakeData = std::mem::transmute(sym("mj_makeData"));
            let state_size: StateSize = std::mem::transmute(sym("mj_stateSize"));
            let c_mjcf =
                CString::new(mjcf).unwrap_or_else(|_| fail(format!("{mjcf}: a NUL in the path")));
            let mut error = [0 as c_char; 1000];
            let model = load_xml(c_mjcf.as_ptr(), std::ptr::null(), error.as_mut_ptr(), 1000);
            if model.is_null() {
                let text = std::ffi::CStr::from_ptr(error.as_ptr()).to_string_lossy();
                fail(format!("{mjcf}: MuJoCo cannot load it: {text}"));
            }
            if state_size(model, STATE_QPOS) != 7 {
                fail(format!(
                    "{mjcf}: not the scene of `pegrl scene` (qpos is not one free joint)"
                ));
            }
            MuJoCo {
                model,
                data: make_data(model),
                set_state: std::mem::transmute::<*mut c_void, SetState>(sym("mj_setState")),
                kinematics: std::mem::transmute::<*mut c_void, Stage>(sym("mj_kinematics")),
                collision: std::mem::transmute::<*mut c_void, Stage>(sym("mj_collision")),
            }
        }
    }

    /// Place the peg at `qpos` (tip in m, rotation w x y z) and compute the geoms' poses.
    fn place(&mut self, qpos: &[f64; 7]) {
        // SAFETY: model and data come from mj_loadXML and mj_makeData; qpos has the 7
        // entries mj_stateSize reported.
        unsafe {
            (self.set_state)(self.model, self.data, qpos.as_ptr(), STATE_QPOS);
            (self.kinematics)(self.model, self.data);
        }
    }

    fn collide(&mut self) {
        // SAFETY: as in `place`.
        unsafe { (self.collision)(self.model, self.data) }
    }
}

/// A pose set: pegrl's poses and MuJoCo's qpos of each.
struct PoseSet {
    name: String,
    poses: Vec<PegPose>,
    qpos: Vec<[f64; 7]>,
}

fn read_set(path: &str) -> PoseSet {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| fail(format!("{path}: {e}")));
    let mut lines = text.lines();
    let header = "tip_x_mm,tip_y_mm,tip_z_mm,qw,qx,qy,qz";
    if lines.next() != Some(header) {
        fail(format!("{path}: the header must be {header}"));
    }
    let (mut poses, mut qpos) = (Vec::new(), Vec::new());
    for (i, line) in lines.enumerate() {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .filter(|v: &Vec<f64>| v.len() == 7)
            .unwrap_or_else(|| fail(format!("{path}, line {}: not 7 finite numbers", i + 2)));
        let rotation = Rot3::from_xyzw(v[4], v[5], v[6], v[3]).normalize();
        poses.push(PegPose { tip: Vector::new(v[0], v[1], v[2]), rotation });
        qpos.push([v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3, v[3], v[4], v[5], v[6]]);
    }
    if poses.is_empty() {
        fail(format!("{path}: no poses"));
    }
    let name = std::path::Path::new(path)
        .file_stem()
        .map_or_else(|| path.to_string(), |s| s.to_string_lossy().into_owned());
    PoseSet { name, poses, qpos }
}

fn median(samples: &mut [f64]) -> f64 {
    percentile(samples, 0.5)
}

fn percentile(samples: &mut [f64], q: f64) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[((samples.len() - 1) as f64 * q).round() as usize]
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut rounds = 21usize;
    if let Some(i) = args.iter().position(|a| a == "--rounds") {
        rounds = args
            .get(i + 1)
            .and_then(|s| s.parse().ok())
            .filter(|&n| (1..=10_000).contains(&n))
            .unwrap_or_else(|| fail("--rounds takes a whole number in 1..=10000".into()));
        args.drain(i..i + 2);
    }
    if args.len() < 3 {
        eprintln!("usage: bench_mujoco LIBMUJOCO MJCF POSES.csv… [--rounds N]");
        std::process::exit(2);
    }
    let mut mujoco = MuJoCo::load(&args[0], &args[1]);
    let sets: Vec<PoseSet> = args[2..].iter().map(|p| read_set(p)).collect();
    let scene = Scene::new(&GeometryConfig::default());
    let mut model = ContactModel::new(ContactConfig::default());
    println!("load average before: {}", load_average());
    // Per set: every call's µs for pegrl and MuJoCo, and each round's ratio of medians.
    let mut samples: Vec<[Vec<f64>; 2]> = sets.iter().map(|_| [Vec::new(), Vec::new()]).collect();
    let mut ratios: Vec<Vec<f64>> = sets.iter().map(|_| Vec::new()).collect();
    for round in 0..=rounds {
        for (s, set) in sets.iter().enumerate() {
            let mut round_samples = [Vec::new(), Vec::new()];
            for engine in [round % 2, 1 - round % 2] {
                for (pose, qpos) in set.poses.iter().zip(&set.qpos) {
                    let us = if engine == 0 {
                        let t = Instant::now();
                        black_box(model.points(&scene, pose));
                        t.elapsed().as_secs_f64() * 1e6
                    } else {
                        mujoco.place(qpos);
                        let t = Instant::now();
                        mujoco.collide();
                        t.elapsed().as_secs_f64() * 1e6
                    };
                    round_samples[engine].push(us);
                }
            }
            // Round 0 warms both up and is not counted.
            if round > 0 {
                let [pegrl, mj] = &mut round_samples;
                ratios[s].push(median(mj) / median(pegrl));
                samples[s][0].extend_from_slice(pegrl);
                samples[s][1].extend_from_slice(mj);
            }
        }
    }
    println!("load average after: {}", load_average());
    println!(
        "µs per call, {rounds} interleaved rounds, one thread (pegrl: ContactModel::points; \
         MuJoCo 4: mj_collision)"
    );
    for (s, set) in sets.iter().enumerate() {
        let [pegrl, mj] = &mut samples[s];
        let (pm, mm) = (median(pegrl), median(mj));
        let r = &mut ratios[s];
        r.sort_by(f64::total_cmp);
        println!(
            "{:<14} n {:>6}  pegrl median {pm:7.2} (p10 {:6.2}, p90 {:6.2})  MuJoCo median {mm:7.2} \
             (p10 {:6.2}, p90 {:6.2})  MuJoCo/pegrl {:.2} (rounds {:.2}–{:.2})",
            set.name,
            pegrl.len(),
            percentile(pegrl, 0.1),
            percentile(pegrl, 0.9),
            percentile(mj, 0.1),
            percentile(mj, 0.9),
            mm / pm,
            r[0],
            r[r.len() - 1],
        );
    }
}
