use super::*;
use proptest::prelude::*;
use wec_messages::{Estimate, PlantTruth, SensorSample};

fn sample(seq: u64, sample_time_ns: u64, z_m: f64, f_em_n: f64) -> SensorSample {
    SensorSample {
        seq,
        sample_time_ns,
        z_m,
        f_em_n,
        ..Default::default()
    }
}

fn write_all<T: CsvRecord>(records: &[T]) -> String {
    let mut w = CsvWriter::for_record::<T>(Vec::new()).unwrap();
    for r in records {
        w.write(r).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn rows_have_the_documented_columns() {
    assert_eq!(
        write_all(&[sample(7, 1_500_000_000, 0.25, -1e5)]),
        "t_s,z_m,f_em_n,seq\n1.5,0.25,-100000,7\n"
    );
    let truth = PlantTruth {
        seq: 3,
        sample_time_ns: 2_000_000,
        eta_m: 1.0,
        f_ex_n: 2.0,
        z_m: 3.0,
        v_mps: 4.0,
        f_em_n: 5.0,
        power_w: 6.5,
        ..Default::default()
    };
    // The truth topic has no v_f: written empty.
    assert_eq!(
        write_all(&[truth]),
        format!("{TRUTH_HEADER}\n0.002,1,2,3,4,5,6.5,,3\n")
    );
    let mut w = CsvWriter::new(Vec::new(), TRUTH_HEADER).unwrap();
    w.write_truth(&truth, Some(-0.0)).unwrap();
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(text.ends_with("\n0.002,1,2,3,4,5,6.5,-0,3\n"), "{text}");

    let estimate = Estimate {
        seq: 9,
        sample_time_ns: 1_000,
        f_ex_n: 1.25,
        v_mps: -0.5,
        z_m: f64::NAN,
        var_f_ex_n2: 1e6,
        var_v_m2ps2: 1e-6,
        nis: f64::INFINITY,
        flags: 0x21,
        ..Default::default()
    };
    assert_eq!(
        write_all(&[estimate]),
        format!("{ESTIMATES_HEADER}\n0.000001,1.25,-0.5,NaN,1000000,0.000001,inf,33,9\n")
    );
}

#[test]
fn extra_columns_after_the_estimate_fields() {
    let header = format!("{ESTIMATES_HEADER},v_ref_mps,latency_ns");
    let mut w = CsvWriter::new(Vec::new(), &header).unwrap();
    let e = Estimate {
        sample_time_ns: 9_000_000,
        ..Default::default()
    };
    w.estimate_fields(&e).unwrap();
    w.f64(0.5).unwrap();
    w.u64(41_000).unwrap();
    w.end_row().unwrap();
    // a row with a missing field is refused
    w.estimate_fields(&e).unwrap();
    assert!(w.end_row().is_err());
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(text.starts_with(&format!("{header}\n0.009,0,0,0,0,0,0,0,0,0.5,41000\n")));
    // the estimates reader reads it, ignoring the extra columns
    let rows: Vec<_> = EstimatesCsvReader::from_reader(text.as_bytes(), "c.csv")
        .unwrap()
        .collect();
    assert_eq!(rows[0].as_ref().unwrap().sample_time_ns, 9_000_000);
}

#[test]
fn sensors_round_trip_bit_exactly() {
    let samples = [
        sample(0, 0, 0.1, -0.0),
        sample(1, 100_000, -1.234_567_890_123_456_7e-300, 6.02e23),
        sample(5, 999_999_999_999_999, f64::NAN, f64::NEG_INFINITY),
        sample(u64::MAX, 123_456_789, f64::MIN_POSITIVE, f64::MAX),
        sample(6, u64::MAX, f64::from_bits(1), 1e300),
    ];
    let rows = parse_sensors_csv(&write_all(&samples), "mem.csv").unwrap();
    assert_eq!(rows.len(), samples.len());
    for (row, s) in rows.iter().zip(&samples) {
        assert_eq!((row.seq, row.sample_time_ns), (s.seq, s.sample_time_ns));
        assert!(same(row.z_m, s.z_m) && same(row.f_em_n, s.f_em_n));
    }
    assert_eq!(rows[0].line, 2);
}

#[test]
fn older_files_and_other_column_orders_are_read() {
    // `wec-sim record` before seq: the row index is the seq
    let text = "t_s,z_m,f_em_n\n0,1,2\n\n0.001,3,4\r\n0.002,bad,6\n0.003,7,8";
    let rows: Vec<_> = SensorsCsvReader::from_reader(text.as_bytes(), "sim.csv")
        .unwrap()
        .collect();
    assert_eq!(rows.len(), 4);
    let ok = |i: usize| rows[i].as_ref().unwrap();
    assert_eq!((ok(0).seq, ok(0).line), (0, 2));
    assert_eq!((ok(1).seq, ok(1).line, ok(1).z_m), (1, 4, 3.0));
    // the malformed row keeps its index: the next row is seq 3
    assert_eq!(rows[2].as_ref().unwrap_err().line(), Some(5));
    assert_eq!((ok(3).seq, ok(3).sample_time_ns), (3, 3_000_000));

    // by name, in any order, unknown columns ignored; old t_s text (ns * 1e-9) exact
    let text = "seq,note,f_em_n,z_m,t_s\n4,x,2,1,0.0000010000000000000002\n";
    let rows = parse_sensors_csv(text, "o.csv").unwrap();
    assert_eq!(
        (
            rows[0].seq,
            rows[0].sample_time_ns,
            rows[0].z_m,
            rows[0].f_em_n
        ),
        (4, 1_000, 1.0, 2.0)
    );

    // truth: `wec-sim record` before seq, `wec-record` before v_f_mps, and the current header
    for (header, row) in [
        (
            "t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,v_f_mps",
            "0.001,1,2,3,4,5,6,7",
        ),
        (
            "t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,seq",
            "0.001,1,2,3,4,5,6,1",
        ),
        (TRUTH_HEADER, "0.001,1,2,3,4,5,6,,1"),
        ("v_mps,x,t_s,f_ex_n", "4,zz,0.001,2"),
    ] {
        let text = format!("{header}\n{row}\n");
        let r = TruthCsvReader::from_reader(text.as_bytes(), "t.csv")
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        assert_eq!(
            (r.sample_time_ns, r.f_ex_n, r.v_mps),
            (1_000_000, 2.0, 4.0),
            "{header}"
        );
        assert_eq!(r.v_f_mps, header.ends_with("v_f_mps").then_some(7.0));
    }
    let e = TruthCsvReader::from_reader(&b"t_s,f_ex_n\n0,1\n"[..], "u.csv").unwrap_err();
    assert!(e.to_string().contains("no column `v_mps`"), "{e}");
}

#[test]
fn errors_name_file_line_column_and_value() {
    let text = "\u{feff}t_s, z_m ,f_em_n,seq\n0,1,2,0\n-1,1,2,1\n0.1,x\u{7},2,2\n0.2,1,2\n0.3,1,2,-4\n0.4,nan,INF,5\n";
    let mut reader = SensorsCsvReader::from_reader(text.as_bytes(), "data/s.csv").unwrap();
    assert!(reader.has_seq());
    assert!(reader.next().unwrap().is_ok());
    let msgs: Vec<String> = reader
        .by_ref()
        .take(4)
        .map(|r| r.unwrap_err().to_string())
        .collect();
    assert_eq!(
        msgs,
        [
            "data/s.csv:3: column 1 (`t_s`) = `-1`: must be a finite number of seconds >= 0 (and < 1.8e10)",
            "data/s.csv:4: column 2 (`z_m`) = `x\\u{7}`: must be a number (NaN, inf and -inf included)",
            "data/s.csv:5: 3 columns, expected 4 (`t_s,z_m,f_em_n,seq`)",
            "data/s.csv:6: column 4 (`seq`) = `-4`: must be a decimal unsigned integer",
        ]
    );
    let last = reader.next().unwrap().unwrap();
    assert!(last.z_m.is_nan() && last.f_em_n == f64::INFINITY);
    assert!(reader.next().is_none());
    assert!(reader.next().is_none());
}

#[test]
fn value_errors_give_their_column_number_and_rule() {
    let e = parse_sensors_csv("t_s,z_m,f_em_n\n0,x,1\n", "n.csv").unwrap_err();
    assert_eq!((e.line(), e.column_number()), (Some(2), Some(2)));
    assert!(matches!(
        e,
        CsvError::Value {
            rule: ValueRule::Number,
            ..
        }
    ));
    let e = parse_sensors_csv("seq,t_s,z_m,f_em_n\nx,0,1,2\n", "n.csv").unwrap_err();
    assert_eq!(e.column_number(), Some(1));
    let e = parse_sensors_csv("t_s,z_m,f_em_n\n0,1\n", "n.csv").unwrap_err();
    assert_eq!(e.column_number(), None);
    assert!(e.is_row_error() && e.is_input_error());
}

#[test]
fn strict_reader_stops_at_the_first_bad_row() {
    let e = parse_sensors_csv("t_s,z_m,f_em_n\n0,1,2\n0.1,1,2,3\n", "f.csv").unwrap_err();
    assert_eq!(
        e.to_string(),
        "f.csv:3: 4 columns, expected 3 (`t_s,z_m,f_em_n`)"
    );
}

#[test]
fn file_level_errors() {
    let e = parse_sensors_csv("", "e.csv").unwrap_err();
    assert!(e.to_string().starts_with("e.csv: empty file"), "{e}");
    let e = parse_sensors_csv("\n\ntime,z\n", "h.csv").unwrap_err();
    assert_eq!(
        e.to_string(),
        "h.csv:3: header `time,z`: no column `t_s`: a sensors file has the columns \
         `t_s,z_m,f_em_n,seq` (found by name, `seq` optional)"
    );
    assert!(!e.is_row_error());
    let e = read_sensors_csv("/nonexistent/x.csv").unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/x.csv: "), "{e}");
    let bytes: &[u8] = b"t_s,z_m,f_em_n\n0,\xff,1\n0,1,2\n";
    let rows: Vec<_> = SensorsCsvReader::from_reader(bytes, "b.csv")
        .unwrap()
        .collect();
    assert_eq!(
        rows[0].as_ref().unwrap_err().to_string(),
        "b.csv:2: not UTF-8 text"
    );
    assert_eq!(rows[1].as_ref().unwrap().seq, 1);
}

#[test]
fn over_long_lines_and_quotes_are_row_errors() {
    let long = "9".repeat(MAX_LINE_BYTES * 3);
    let text = format!("t_s,z_m,f_em_n\n{long}\n0,\"1,2\n0.001,1,2\n");
    let rows: Vec<_> = SensorsCsvReader::from_reader(text.as_bytes(), "l.csv")
        .unwrap()
        .collect();
    assert_eq!(rows.len(), 3);
    assert!(matches!(
        rows[0],
        Err(CsvError::LineTooLong { line: 2, .. })
    ));
    // a stray quote is a bad value, not the start of a field spanning lines
    assert!(matches!(rows[1], Err(CsvError::Value { line: 3, .. })));
    assert_eq!(rows[2].as_ref().unwrap().line, 4);
}

#[test]
fn estimates_round_trip_bit_for_bit() {
    let e = Estimate {
        seq: 42,
        sample_time_ns: 42_000_000,
        f_ex_n: 0.1 + 0.2,
        v_mps: -1.0 / 3.0,
        z_m: 1e-300,
        var_f_ex_n2: 1.6e9,
        var_v_m2ps2: f64::MIN_POSITIVE,
        nis: 0.0,
        flags: u32::MAX,
        ..Estimate::default()
    };
    let text = write_all(&[e]);
    let r = EstimatesCsvReader::from_reader(text.as_bytes(), "e.csv")
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    assert_eq!(
        (
            r.t_s,
            r.sample_time_ns,
            r.f_ex_n,
            r.v_mps,
            r.z_m,
            r.var_f_ex,
            r.var_v,
            r.nis
        ),
        (
            0.042,
            42_000_000,
            e.f_ex_n,
            e.v_mps,
            e.z_m,
            e.var_f_ex_n2,
            e.var_v_m2ps2,
            0.0
        )
    );
    assert_eq!((r.flags, r.seq), (u32::MAX, 42));
}

/// Any f64 bit pattern, with the awkward values often.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<u64>().prop_map(f64::from_bits),
        (0u64..1 << 52).prop_map(f64::from_bits),
        prop::sample::select(vec![
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            f64::MAX,
            1e300,
            1e-7
        ]),
    ]
}

proptest! {
    #[test]
    fn t_s_is_exact(ns in 0u64..1_000_000_000_000_000) {
        let text = TimeText::new(ns);
        prop_assert_eq!(parse_t_s(text.as_str()), Some(ns));
        prop_assert_eq!(t_s(ns), text.as_str().parse::<f64>().unwrap());
        // the files of older writers read the same
        prop_assert_eq!(parse_t_s(&format!("{}", ns as f64 * 1e-9)), Some(ns));
    }

    #[test]
    fn any_t_s_round_trips(ns: u64) {
        prop_assert_eq!(parse_t_s(TimeText::new(ns).as_str()), Some(ns));
    }

    #[test]
    fn sensors_round_trip(seq: u64, ns: u64, z in any_f64(), f in any_f64()) {
        let s = sample(seq, ns, z, f);
        let rows = parse_sensors_csv(&write_all(&[s]), "p.csv").unwrap();
        prop_assert_eq!(rows.len(), 1);
        prop_assert_eq!((rows[0].seq, rows[0].sample_time_ns), (seq, ns));
        prop_assert!(same(rows[0].z_m, z) && same(rows[0].f_em_n, f));
    }

    #[test]
    fn truth_round_trips(
        seq: u64, ns: u64, v in prop::collection::vec(any_f64(), 6), v_f in prop::option::of(any_f64())
    ) {
        let t = PlantTruth {
            seq, sample_time_ns: ns, eta_m: v[0], f_ex_n: v[1], z_m: v[2], v_mps: v[3],
            f_em_n: v[4], power_w: v[5], ..Default::default()
        };
        let mut w = CsvWriter::new(Vec::new(), TRUTH_HEADER).unwrap();
        w.write_truth(&t, v_f).unwrap();
        let text = w.into_inner().unwrap();
        let r = TruthCsvReader::from_reader(&text[..], "t.csv").unwrap().next().unwrap().unwrap();
        prop_assert_eq!((r.seq, r.sample_time_ns), (Some(seq), ns));
        let got = [r.eta_m.unwrap(), r.f_ex_n, r.z_m.unwrap(), r.v_mps, r.f_em_n.unwrap(), r.power_w.unwrap()];
        for (a, b) in got.iter().zip(&v) {
            prop_assert!(same(*a, *b));
        }
        prop_assert_eq!(r.v_f_mps.is_some(), v_f.is_some());
        if let (Some(a), Some(b)) = (r.v_f_mps, v_f) {
            prop_assert!(same(a, b));
        }
    }

    #[test]
    fn estimates_round_trip(seq: u64, ns: u64, flags: u32, v in prop::collection::vec(any_f64(), 6)) {
        let e = Estimate {
            seq, sample_time_ns: ns, flags, f_ex_n: v[0], v_mps: v[1], z_m: v[2],
            var_f_ex_n2: v[3], var_v_m2ps2: v[4], nis: v[5], ..Default::default()
        };
        let text = write_all(&[e]);
        let r = EstimatesCsvReader::from_reader(text.as_bytes(), "e.csv").unwrap().next().unwrap().unwrap();
        prop_assert_eq!((r.seq, r.sample_time_ns, r.flags), (seq, ns, flags));
        let got = [r.f_ex_n, r.v_mps, r.z_m, r.var_f_ex, r.var_v, r.nis];
        for (a, b) in got.iter().zip(&v) {
            prop_assert!(same(*a, *b));
        }
    }

    #[test]
    fn f64_text_is_display(x in any_f64()) {
        let text = F64Text::new(x);
        prop_assert_eq!(text.as_str(), x.to_string());
    }

    #[test]
    fn readers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        for header in [&b""[..], SENSORS_HEADER.as_bytes(), b"t_s,z_m,f_em_n\n", TRUTH_HEADER.as_bytes(), ESTIMATES_HEADER.as_bytes()] {
            let mut text = header.to_vec();
            if !header.is_empty() && !header.ends_with(b"\n") {
                text.push(b'\n');
            }
            text.extend_from_slice(&bytes);
            if let Ok(reader) = SensorsCsvReader::from_reader(&text[..], "fuzz.csv") {
                for row in reader.take(1000) {
                    let _ = row.map_err(|e| e.to_string());
                }
            }
            if let Ok(reader) = TruthCsvReader::from_reader(&text[..], "fuzz.csv") {
                for row in reader.take(1000) {
                    let _ = row.map_err(|e| e.to_string());
                }
            }
            if let Ok(reader) = EstimatesCsvReader::from_reader(&text[..], "fuzz.csv") {
                for row in reader.take(1000) {
                    let _ = row.map_err(|e| e.to_string());
                }
            }
        }
    }

    #[test]
    fn t_s_parse_never_panics(s in "\\PC{0,40}") {
        let _ = parse_t_s(&s);
    }
}
