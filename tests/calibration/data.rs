//! CSV reader errors name the file, line and column, and no input makes it panic.

use dibble::batch::data::{parse_dataset, read_dataset, DataError};
use dibble::calibrate::levels::parse_factor_levels;
use proptest::prelude::*;
use std::path::Path;

fn columns(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn reads_named_columns_in_requested_order() {
    let text = b"run,B,A,y\n1,0.5,-1,3.25\n2, 1 ,0,4\n";
    let data = parse_dataset("runs.csv", text, &columns(&["A", "B"]), &columns(&["y"])).unwrap();
    assert_eq!(data.factors, vec![vec![-1.0, 0.5], vec![0.0, 1.0]]);
    assert_eq!(data.response("y").unwrap(), &[3.25, 4.0]);
    assert_eq!(data.lines, vec![2, 3]);
}

#[test]
fn missing_column_names_file_and_column() {
    let error = parse_dataset(
        "runs.csv",
        b"A,B\n1,2\n",
        &columns(&["A"]),
        &columns(&["y"]),
    )
    .unwrap_err();
    assert!(matches!(error, DataError::MissingColumn { line: 1, .. }));
    let message = error.to_string();
    assert!(
        message.starts_with("runs.csv: line 1 (header):"),
        "{message}"
    );
    assert!(message.contains("runs.csv"), "{message}");
    assert!(message.contains("`y`"), "{message}");
    assert!(message.contains("A, B"), "{message}");
}

#[test]
fn header_after_blank_lines_is_located() {
    let error = parse_dataset(
        "runs.csv",
        b"\n\nA,B\n1,2\n",
        &columns(&["A"]),
        &columns(&["y"]),
    )
    .unwrap_err();
    assert!(
        matches!(error, DataError::MissingColumn { line: 3, .. }),
        "{error}"
    );
}

#[test]
fn non_number_names_file_line_and_column() {
    let text = b"A,y\n1,2\n\n0,oops\n";
    let error = parse_dataset("runs.csv", text, &columns(&["A"]), &columns(&["y"])).unwrap_err();
    assert_eq!(
        error,
        DataError::NotANumber {
            file: "runs.csv".into(),
            line: 4,
            column: "y".into(),
            value: "oops".into()
        }
    );
    let message = error.to_string();
    assert!(
        message.contains("runs.csv: line 4, column `y`"),
        "{message}"
    );
    assert!(message.contains("expected a finite number"), "{message}");
}

#[test]
fn empty_cell_and_nan_are_not_numbers() {
    for text in [&b"A,y\n1,\n"[..], b"A,y\n1,NaN\n", b"A,y\ninf,1\n"] {
        let error = parse_dataset("t.csv", text, &columns(&["A"]), &columns(&["y"])).unwrap_err();
        assert!(
            matches!(error, DataError::NotANumber { line: 2, .. }),
            "{error}"
        );
    }
}

#[test]
fn short_line_names_the_line() {
    let error =
        parse_dataset("t.csv", b"A,B,y\n1,2\n", &columns(&["A"]), &columns(&["y"])).unwrap_err();
    let message = error.to_string();
    assert!(message.starts_with("t.csv: line 2:"), "{message}");
    assert!(message.contains("`y`"), "{message}");
}

#[test]
fn empty_file_and_header_only_are_reported() {
    let error = parse_dataset("e.csv", b"", &columns(&["A"]), &columns(&["y"])).unwrap_err();
    assert!(error.to_string().contains("e.csv: empty file"), "{error}");
    let error = parse_dataset("h.csv", b"A,y\n", &columns(&["A"]), &columns(&["y"])).unwrap_err();
    assert!(
        error.to_string().contains("h.csv: no data lines"),
        "{error}"
    );
}

#[test]
fn invalid_utf8_is_an_error() {
    let error = parse_dataset(
        "b.csv",
        b"A,y\n1,\xff\xfe\n",
        &columns(&["A"]),
        &columns(&["y"]),
    )
    .unwrap_err();
    assert!(error.to_string().starts_with("b.csv: line 2"), "{error}");
}

#[test]
fn unreadable_file_names_the_path() {
    let error = read_dataset(
        Path::new("/nonexistent/dir/runs.csv"),
        &columns(&["A"]),
        &columns(&["y"]),
    )
    .unwrap_err();
    assert!(
        error.to_string().contains("/nonexistent/dir/runs.csv"),
        "{error}"
    );
}

#[test]
fn factor_levels_with_unequal_spacing() {
    let text = b"factor,name,unit,low_-1,mid_0,high_+1\n\
        A,restitution,,0.26,0.37,0.48\nB,friction,,0.75,0.84,0.92\n";
    let levels = parse_factor_levels("levels.csv", text).unwrap();
    assert_eq!(levels[0].factor.mid, None, "evenly spaced needs no mid");
    assert_eq!(levels[1].factor.mid, Some(0.84));
    assert!(levels[1].matches_column("B_coded"));
    assert!(levels[1].matches_column("friction"));
    let bad = b"factor,name,unit,low_-1,mid_0,high_+1\nA,x,,1,0.5,2\n";
    let error = parse_factor_levels("levels.csv", bad).unwrap_err();
    assert!(
        error.to_string().starts_with("levels.csv: line 2:"),
        "{error}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn reader_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = parse_dataset("fuzz.csv", &bytes, &columns(&["A", "B"]), &columns(&["y"]));
        let _ = parse_factor_levels("fuzz.csv", &bytes);
    }

    #[test]
    fn reader_never_panics_on_csv_like_text(text in "[A-Cy,.0-9\\-\" \n\r]{0,200}") {
        let _ = parse_dataset("fuzz.csv", text.as_bytes(), &columns(&["A"]), &columns(&["y"]));
    }
}
