//! The car through the generic Task seam is the car through its own world, bit for bit;
//! the registry names what it cannot read.

use host_sim::scenario::{Scenario, BUILTIN};
use host_sim::task::{Registry, Task, TaskRun};
use host_sim::world::{run, sample_start, wind_sequence, MathChoice, Run};

#[test]
fn the_car_as_a_task_is_bit_identical_to_its_world() {
    for (name, _) in BUILTIN {
        let sc = Scenario::builtin(name).unwrap();
        let task: &dyn Task = &sc;
        assert_eq!(task.plant(), "car");
        assert_eq!(task.feature_names().len(), sc.num_features());
        for seed in [1u64, 7] {
            let start = sample_start(&sc, seed);
            assert_eq!(task.sample_start(seed), start.to_vec());
            for math in [MathChoice::Libm, MathChoice::Mixed, MathChoice::F64] {
                let wind = wind_sequence(&sc, seed);
                let mut direct = Run::new(&sc, &sc.true_weights, start);
                direct.math = math;
                direct.wind = Some(&wind);
                let expected = run(&direct).unwrap().true_cost;
                let w = task.true_weights();
                let mut r = TaskRun::new(&w, &start);
                r.math = math;
                r.wind_seed = Some(seed);
                let got = task.rollout(&r).unwrap().true_cost;
                assert_eq!(
                    got.to_bits(),
                    expected.to_bits(),
                    "{name} seed {seed} {math:?}"
                );
            }
        }
    }
}

#[test]
fn the_registry_loads_built_ins_and_names_unknown_plants() {
    let reg = Registry::car();
    assert_eq!(
        reg.builtin_names(),
        ["finite-horizon", "local-opt", "replanning"]
    );
    assert_eq!(reg.load("local-opt").unwrap().name(), "local-opt");
    let e = reg.parse("plant = \"boat\"\nname = \"x\"").unwrap_err();
    assert_eq!(e.field, "plant");
    assert!(e.to_string().contains("unknown plant \"boat\""), "{e}");
    let e = reg.load("no/such/file.toml").unwrap_err();
    assert!(e.to_string().contains("not a built-in"), "{e}");
}
