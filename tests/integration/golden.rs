//! The paper's model against its golden CSV, compared numerically.

use crate::support::*;
use stockflow::RunRequest;
use stockflow::output::CsvSink;

const REL: f64 = 1e-9;
const ABS: f64 = 1e-12;

#[test]
fn ship_autopilot_matches_its_golden_csv() {
    let path = root().join("tests/golden/ship_autopilot.csv");
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let session = session(&listing);
    if blessing() {
        let mut sink = CsvSink::new(Vec::new());
        session.run(&RunRequest::default(), &mut sink).unwrap();
        let csv = String::from_utf8(sink.into_inner().unwrap()).unwrap();
        std::fs::write(&path, format!("# regenerate: {REGENERATE}\n{csv}")).unwrap();
        return;
    }
    let actual = session.table(&RunRequest::default()).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header[0], "time");
    assert_eq!(header[1..], actual.columns[..], "columns differ");
    let rows: Vec<Vec<f64>> = reader
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), actual.rows.len(), "row count differs");
    assert_eq!(rows.len(), 201);
    for (i, (expected, got)) in rows.iter().zip(&actual.rows).enumerate() {
        assert!(
            close(expected[0], actual.times[i], REL, ABS),
            "time of row {i}"
        );
        for (c, (e, g)) in expected[1..].iter().zip(got).enumerate() {
            assert!(
                close(*e, *g, REL, ABS),
                "{} at time {}: golden {e}, got {g}",
                header[c + 1],
                expected[0]
            );
        }
    }
}
