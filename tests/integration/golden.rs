//! Every model in `models/` against its golden CSV, run through the command line and compared
//! numerically (absolute and relative tolerance), one test per model.

use crate::support::*;
use std::process::Command;

const REL: f64 = 1e-9;
const ABS: f64 = 1e-12;

fn parse(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn check_model(name: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args(["run", &format!("models/{name}.lst")])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let actual = String::from_utf8(out.stdout).unwrap();
    let path = root().join(format!("tests/golden/{name}.csv"));
    if blessing() {
        std::fs::write(&path, format!("# regenerate: {REGENERATE}\n{actual}")).unwrap();
        return;
    }
    let golden = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run `{REGENERATE}`", path.display()));
    let (header, expected) = parse(&golden);
    let (columns, rows) = parse(&actual);
    assert_eq!(header, columns, "{name}: columns differ");
    assert_eq!(expected.len(), rows.len(), "{name}: row count differs");
    for (e_row, a_row) in expected.iter().zip(&rows) {
        for (c, (e, a)) in e_row.iter().zip(a_row).enumerate() {
            assert!(
                close(*e, *a, REL, ABS),
                "{name}: {} at time {}: golden {e}, got {a}",
                header[c],
                e_row[0]
            );
        }
    }
}

macro_rules! golden {
    ($($model:ident),* $(,)?) => {
        $(
            #[test]
            fn $model() {
                check_model(stringify!($model));
            }
        )*

        #[test]
        fn every_model_has_a_golden_test() {
            let listed: Vec<String> = std::fs::read_dir(root().join("models"))
                .unwrap()
                .filter_map(|e| {
                    let path = e.unwrap().path();
                    (path.extension()? == "lst").then(|| path.file_stem().unwrap().to_string_lossy().into_owned())
                })
                .collect();
            let tested = [$(stringify!($model)),*];
            for model in &listed {
                assert!(tested.contains(&model.as_str()), "models/{model}.lst has no golden test");
            }
        }
    };
}

golden!(
    ship_autopilot,
    smoothing_step,
    material_delay_pulse,
    lookup_driven
);
