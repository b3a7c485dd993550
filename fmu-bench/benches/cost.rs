//! Where the cost of a communication step goes, through the C ABI of the packaged FMUs
//! (issue 8, items 1, 2, 3 and 5), timed by criterion.
//!
//! Run by `cargo xtask bench` (which packages the FMUs first and prints the table); alone,
//! `cargo bench -p fmu-bench --bench cost` loads `target/release/libhdd_servo_fmu.so`.
//! `HDD_BENCH_QUICK=1` shortens every span and measurement to check the machinery only.

use criterion::{Criterion, SamplingMode};
use fmu_bench::cabi::{vr, AbiError, Fmu, Instance};
use fmu_bench::results::{
    criterion_fastest_ns, criterion_median_ns, duration, out_dir, write, Row,
};
use fmu_bench::rounds::{scaled, spread, summarise, Summary};
use fmu_bench::workload::{
    measurements, native_plant_pass, paper_config, quick, Controls, LoopFmus,
};
use hdd_servo_fmu::closed_loop::{run, LoopConfig};
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

/// The paper's communication step.
const H: f64 = 1e-4;
/// Lattice sizes of the controller bench (nodes per axis; the network has n² nodes).
const NODES: [usize; 6] = [3, 5, 7, 10, 11, 21];
/// Issue 8's targets: the 10 s loop in at most 25 ms (400× real time), and the 5×5
/// controller step in at most 150 ns.
const LOOP_TARGET_NS: f64 = 25e6;
const CONTROLLER_TARGET_NS: f64 = 150.0;
/// Communication steps of the plant sweep (items 2 and 5).
const PLANT_STEPS: [f64; 6] = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

struct Bench {
    c: Criterion,
    dir: std::path::PathBuf,
    rows: Vec<Row>,
    quick: bool,
}

impl Bench {
    fn median(&self, group: &str, id: &str) -> f64 {
        criterion_median_ns(&self.dir, group, id)
    }

    fn fastest(&self, group: &str, id: &str) -> f64 {
        criterion_fastest_ns(&self.dir, group, id)
    }

    fn row(&mut self, item: u8, case: impl Into<String>, value: String, note: impl Into<String>) {
        self.rows.push(Row {
            item,
            case: case.into(),
            value,
            note: note.into(),
        });
    }
}

/// A controller at `nodes` per axis, initialised; `Err` if the FMU refuses the lattice.
fn controller(fmu: &Fmu, nodes: usize) -> Result<Instance<'_>, AbiError> {
    let mut c = fmu.instantiate::<AdaptiveFmu>()?;
    c.set_integer(vr::<AdaptiveFmu>("rbf_nodes")?, nodes as i32)?;
    c.initialize(0.0)?;
    Ok(c)
}

/// Item 1: one controller communication step through the C ABI, against the lattice size.
fn controller_bench(b: &mut Bench, fmu: &Fmu, inputs: &[[f64; 2]]) {
    let y_vr = [
        vr::<AdaptiveFmu>("x").unwrap(),
        vr::<AdaptiveFmu>("v").unwrap(),
    ];
    let u_vr = [vr::<AdaptiveFmu>("u").unwrap()];
    let mut measured = Vec::new();
    let mut group = b.c.benchmark_group("controller");
    for nodes in NODES {
        let mut c = match controller(fmu, nodes) {
            Ok(c) => c,
            Err(e) => {
                b.rows.push(Row {
                    item: 1,
                    case: format!("{nodes}×{nodes} nodes"),
                    value: "refused".into(),
                    note: format!("the FMU refuses rbf_nodes = {nodes}: {e}"),
                });
                continue;
            }
        };
        let mut k = 0usize;
        group.bench_function(format!("set_step_get_{nodes}"), |bencher| {
            bencher.iter_custom(|iters| {
                let start = Instant::now();
                for _ in 0..iters {
                    let y = &inputs[k % inputs.len()];
                    c.set_reals(&y_vr, y).unwrap();
                    c.do_step(k as f64 * H, H).unwrap();
                    black_box(c.get_reals(&u_vr).unwrap());
                    k += 1;
                }
                start.elapsed()
            });
        });
        measured.push(nodes);
    }
    // Today's loop order for comparison: the law read at the point, then the step.
    let mut c = controller(fmu, 5).expect("5×5 is the default lattice");
    let mut k = 0usize;
    group.bench_function("set_get_step_5", |bencher| {
        bencher.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                let y = &inputs[k % inputs.len()];
                c.set_reals(&y_vr, y).unwrap();
                black_box(c.get_reals(&u_vr).unwrap());
                c.do_step(k as f64 * H, H).unwrap();
                k += 1;
            }
            start.elapsed()
        });
    });
    group.finish();
    let mut points = Vec::new();
    for nodes in measured {
        let ns = b.median("controller", &format!("set_step_get_{nodes}"));
        let count = nodes * nodes;
        points.push((count as f64, ns));
        b.row(
            1,
            format!("{nodes}×{nodes} nodes ({count})"),
            duration(ns),
            format!(
                "per step: set x, v; DoStep; get u ({:.1} ns/node)",
                ns / count as f64
            ),
        );
    }
    let ns = b.median("controller", "set_get_step_5");
    b.row(
        1,
        "5×5 nodes, other order",
        duration(ns),
        "per step: set x, v; get u; DoStep",
    );
    if let (Some(first), Some(last)) = (points.first(), points.last()) {
        if last.0 > first.0 {
            let slope = (last.1 - first.1) / (last.0 - first.0);
            b.row(
                1,
                format!("cost against nodes, {}…{}", first.0, last.0),
                format!("{slope:.2} ns/node"),
                format!(
                    "slope between the smallest and largest lattice; intercept {:.0} ns",
                    first.1 - slope * first.0
                ),
            );
        }
    }
}

/// A plant instance marching through the experiment one `fmi2DoStep` at a time, starting
/// over (untimed) when it reaches the end of the controls.
struct PlantMarch<'a> {
    plant: Instance<'a>,
    u_vr: [u32; 1],
    h: f64,
    steps: usize,
    k: usize,
}

impl PlantMarch<'_> {
    fn run(&mut self, controls: &Controls, iters: u64) -> Duration {
        let mut elapsed = Duration::ZERO;
        let mut left = iters;
        while left > 0 {
            if self.k == self.steps {
                self.plant.restart(0.0).unwrap();
                self.k = 0;
            }
            let batch = left.min((self.steps - self.k) as u64);
            let start = Instant::now();
            for _ in 0..batch {
                let t = self.k as f64 * self.h;
                self.plant.set_reals(&self.u_vr, &[controls.at(t)]).unwrap();
                self.plant.do_step(t, self.h).unwrap();
                self.k += 1;
            }
            elapsed += start.elapsed();
            left -= batch;
        }
        elapsed
    }
}

/// Items 2 and 5: the plant's `fmi2DoStep` during the experiment at each communication step.
fn plant_bench(b: &mut Bench, fmu: &Fmu, controls: &Controls) {
    let span = controls.span();
    let mut group = b.c.benchmark_group("plant");
    let mut cases = Vec::new();
    for h in PLANT_STEPS {
        let steps = (span / h).round() as usize;
        let mut plant = fmu.instantiate::<PlantFmu>().unwrap();
        plant.initialize(0.0).unwrap();
        let mut march = PlantMarch {
            plant,
            u_vr: [vr::<PlantFmu>("u").unwrap()],
            h,
            steps,
            k: 0,
        };
        let id = format!("do_step_{h:e}");
        group.bench_function(&id, |bencher| {
            bencher.iter_custom(|iters| march.run(controls, iters));
        });
        cases.push((h, steps, id));
    }
    group.finish();
    for (h, steps, id) in cases {
        let ns = b.median("plant", &id);
        let n = native_plant_pass(controls, h, steps);
        let per = |count: u64| count as f64 / n.steps as f64;
        let native_ns = n.seconds * 1e9 / n.steps as f64;
        b.row(
            2,
            format!("DoStep at h = {h:e} s"),
            duration(ns),
            format!(
                "per DoStep; {:.3} internal steps, {:.4} rejected, {:.3} Jacobians per DoStep; \
                 native Plant::advance {} (one pass); {:.1} µs per simulated s",
                per(n.accepted),
                per(n.rejected),
                per(n.jacobians),
                duration(native_ns),
                ns / h / 1e3,
            ),
        );
    }
    let _ = span;
}

/// Item 3: the whole loop through the C ABI and natively; item 5: against simulated time.
fn loop_bench(b: &mut Bench, fmus: &LoopFmus) {
    let t_end = if b.quick { 0.1 } else { 10.0 };
    let steps = (t_end / H).round() as usize;
    let config = LoopConfig {
        t_end,
        ..paper_config()
    };
    let native_rms = run(&config, |_| {}).unwrap().metrics.rms_error;
    let abi_rms = fmus.run(H, steps).unwrap();
    // The same loop: the native RMS also counts the sample at t_end, so only nearly equal.
    assert!(
        (abi_rms - native_rms).abs() <= 1e-3 * native_rms,
        "RMS e through the C ABI {abi_rms} against native {native_rms}"
    );
    let servo_loop_rms = fmus.run_servo_loop(H, steps).unwrap();
    assert!(
        (servo_loop_rms - abi_rms).abs() <= 1e-12 * abi_rms,
        "RMS e through HddServoLoop {servo_loop_rms} against the two FMUs' {abi_rms}"
    );
    let mut group = b.c.benchmark_group("loop");
    group.sampling_mode(SamplingMode::Flat).sample_size(10);
    group.bench_function("abi", |bencher| {
        bencher.iter(|| black_box(fmus.run(H, steps).unwrap()));
    });
    group.bench_function("servo_loop", |bencher| {
        bencher.iter(|| black_box(fmus.run_servo_loop(H, steps).unwrap()));
    });
    group.bench_function("servo_loop_10", |bencher| {
        bencher.iter(|| black_box(fmus.run_servo_loop(10.0 * H, steps / 10).unwrap()));
    });
    group.bench_function("native", |bencher| {
        bencher.iter(|| black_box(run(&config, |_| {}).unwrap()));
    });
    let spans: [f64; 3] = if b.quick {
        [0.01, 0.1, 1.0]
    } else {
        [1.0, 10.0, 100.0]
    };
    for span in spans {
        let steps = (span / H).round() as usize;
        group.bench_function(format!("abi_{span}s"), |bencher| {
            bencher.iter(|| black_box(fmus.run(H, steps).unwrap()));
        });
    }
    group.finish();
    let abi = b.median("loop", "abi");
    let native = b.median("loop", "native");
    let fastest = b.fastest("loop", "abi");
    let rt = |ns: f64| t_end / (ns * 1e-9);
    b.row(
        3,
        format!("loop through the C ABI, {t_end} s at h = 1e-4"),
        duration(abi),
        format!(
            "{:.0}× real time; {} per step; fastest sample {} ({:.0}×); RMS e {abi_rms:.5} m \
             (native {native_rms:.5})",
            rt(abi),
            duration(abi / steps as f64),
            duration(fastest),
            rt(fastest)
        ),
    );
    for (id, periods) in [("servo_loop", 1), ("servo_loop_10", 10)] {
        let ns = b.median("loop", id);
        let calls = steps / periods;
        b.row(
            3,
            format!("HddServoLoop.fmu, one DoStep per {periods} sampling period(s), {t_end} s"),
            duration(ns),
            format!(
                "{:.0}× real time; {} per DoStep (get e; DoStep); {:.2}× the two FMUs' loop \
                 through the C ABI, {:.2}× the native loop; RMS e {servo_loop_rms:.5} m",
                rt(ns),
                duration(ns / calls as f64),
                ns / abi,
                ns / native
            ),
        );
    }
    b.row(
        3,
        "same loop natively (closed_loop::run)",
        duration(native),
        format!(
            "{:.0}× real time; the FMI layer and the ABI add {:.0} % ({} per step)",
            rt(native),
            (abi / native - 1.0) * 100.0,
            duration((abi - native) / steps as f64)
        ),
    );
    let base = b.median("loop", &format!("abi_{}s", spans[0])) / spans[0];
    for span in spans {
        let ns = b.median("loop", &format!("abi_{span}s"));
        b.row(
            5,
            format!("loop through the C ABI, {span} s"),
            duration(ns),
            format!(
                "{} per simulated s, {:.2}× the {} s run's",
                duration(ns / span),
                ns / span / base,
                spans[0]
            ),
        );
    }
}

/// Items 1 and 3 again, in rounds spread over a minute or more (`fmu_bench::rounds`): the
/// targets against the machine's slow and fast phases, which a criterion run does not span.
fn rounds_bench(b: &mut Bench, fmus: &LoopFmus, inputs: &[[f64; 2]]) {
    let (rounds, every, t_end, controller_steps) = if b.quick {
        (3, Duration::ZERO, 0.1, 2_000)
    } else {
        (60, Duration::from_secs(1), 10.0, 20_000)
    };
    let steps = (t_end / H).round() as usize;
    let mut run_loop = || {
        let start = Instant::now();
        black_box(fmus.run(H, steps).unwrap());
        start.elapsed()
    };
    let y_vr = [
        vr::<AdaptiveFmu>("x").unwrap(),
        vr::<AdaptiveFmu>("v").unwrap(),
    ];
    let u_vr = [vr::<AdaptiveFmu>("u").unwrap()];
    let mut c = controller(&fmus.controller, 5).expect("5×5 is the default lattice");
    let mut k = 0usize;
    let mut step_controller = || {
        let start = Instant::now();
        for _ in 0..controller_steps {
            c.set_reals(&y_vr, &inputs[k % inputs.len()]).unwrap();
            c.do_step(k as f64 * H, H).unwrap();
            black_box(c.get_reals(&u_vr).unwrap());
            k += 1;
        }
        start.elapsed()
    };
    let cases = spread(rounds, every, &mut [&mut run_loop, &mut step_controller]);
    let (loop_rounds, controller_rounds) = (&cases[0], &cases[1]);
    let window = every.as_secs_f64() * rounds as f64;
    // Per 10 s of simulated time, as the target is stated.
    let scale = 10.0 / t_end;
    let s = summarise(&scaled(loop_rounds, scale), LOOP_TARGET_NS);
    let rt = |ns: f64| 10.0 / (ns * 1e-9);
    b.row(
        3,
        format!("loop through the C ABI, {rounds} rounds over {window:.0} s"),
        duration(s.median_ns),
        format!(
            "per 10 s run: {:.0}× real time at the median; {}; {:.0} % of rounds within 25 ms \
             (400×); at the fast phase {} ({:.0}×)",
            rt(s.median_ns),
            spread_note(&s, 1.0, "10 s run"),
            s.within_target * 100.0,
            duration(s.at_fast_phase_ns),
            rt(s.at_fast_phase_ns),
        ),
    );
    let per_step = scaled(controller_rounds, 1.0 / controller_steps as f64);
    let s = summarise(&per_step, CONTROLLER_TARGET_NS);
    b.row(
        1,
        format!("5×5 nodes, {rounds} rounds over {window:.0} s"),
        duration(s.median_ns),
        format!(
            "per step (set x, v; DoStep; get u) over {controller_steps} steps a round; {}; \
             {:.0} % of rounds within 150 ns; at the fast phase {}",
            spread_note(&s, 1e4, "10 000 steps"),
            s.within_target * 100.0,
            duration(s.at_fast_phase_ns),
        ),
    );
}

/// The rounds' spread, the phases' and how well the yardstick cancels them; the cost in
/// yardsticks is given for `per` of the summarised unit (`what`).
fn spread_note(s: &Summary, per: f64, what: &str) -> String {
    format!(
        "fastest {}, slowest {}; the yardstick's slowest round {:.2}× its fastest; \
         cost {:.3} yardsticks per {what} (10th–90th percentile {:.2}–{:.2}× that)",
        duration(s.fastest_ns),
        duration(s.slowest_ns),
        s.phase_spread,
        s.median_ratio * per,
        s.ratio_band.0,
        s.ratio_band.1,
    )
}

fn main() {
    let quick = quick();
    let dir = out_dir().join("criterion");
    let c = Criterion::default().output_directory(Path::new(&dir));
    let c = if quick {
        c.warm_up_time(Duration::from_millis(30))
            .measurement_time(Duration::from_millis(100))
            .sample_size(10)
            .nresamples(1000)
    } else {
        c.warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2))
            .sample_size(20)
    };
    let mut b = Bench {
        c: c.configure_from_args(),
        dir,
        rows: Vec::new(),
        quick,
    };
    let controls = Controls::paper(if quick { 0.2 } else { 10.0 });
    let inputs = measurements(&controls);
    let fmus = LoopFmus::load().unwrap_or_else(|e| panic!("{e} (run `cargo xtask bench`)"));
    controller_bench(&mut b, &fmus.controller, &inputs);
    plant_bench(&mut b, &fmus.plant, &controls);
    loop_bench(&mut b, &fmus);
    rounds_bench(&mut b, &fmus, &inputs);
    b.c.final_summary();
    write("cost", &b.rows);
}
