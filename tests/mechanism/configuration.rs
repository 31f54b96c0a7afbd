//! Driver configurations: the `[mechanism]` table a scenario embeds, and the errors that name
//! the field at fault.

use crate::fixtures::*;
use dibble::mechanism::{Mechanism, MechanismConfig, MechanismError};
use serde::Deserialize;

/// The error of building the planter from `text`: (field, message).
fn planter_error(text: &str) -> (String, String) {
    match Mechanism::new(&config(text), root_dir()) {
        Err(MechanismError::Config { field, message }) => (field, message),
        Err(other) => panic!("not a configuration error: {other}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

/// The planter configuration with `from` replaced by `to`.
fn edited(from: &str, to: &str) -> String {
    let text = planter_toml("kinematic", "", "");
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

#[test]
fn a_scenario_embeds_the_table_as_mechanism() {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Scenario {
        #[allow(dead_code)]
        name: String,
        mechanism: MechanismConfig,
    }
    let text = "name = \"transplant\"\n\
        [mechanism]\nurdf = \"models/duckbill-planter.urdf\"\nstart_time_s = 5.0\n\
        [mechanism.cams.duckbill]\nprofile = [[0.0, 0.0], [85.0, 0.0], [90.0, 12.0], [150.0, 0.0]]\n\
        [mechanism.joints.carriage]\nmode = \"kinematic\"\nspeed_kmh = 1.25\n\
        [mechanism.joints.rotor]\nmode = \"kinematic\"\nplant_spacing_m = 0.3\ncups = 6\ntravel_joint = \"carriage\"\n";
    let mut scenario: Scenario = toml::from_str(text).unwrap();
    for k in 0..6 {
        let mut jaw = dibble::mechanism::JointDriveConfig::new(dibble::mechanism::DriveMode::Motor);
        jaw.cam = Some("duckbill".into());
        jaw.cam_joint = Some("rotor".into());
        jaw.phase_deg = Some(60.0 * k as f64);
        jaw.stiffness_nm_per_rad = Some(30.0);
        scenario
            .mechanism
            .joints
            .insert(format!("cup{k}_jaw_front"), jaw);
    }
    let planter = Mechanism::new(&scenario.mechanism, root_dir()).unwrap();
    // ω = 2π v / (Z S): λ = 2π R / (Z S) = 0.9984 for R = 0.286, S = 0.3.
    let (q, qd) = planter.scheduled_joints(6.0);
    let rotor = planter.joint_index("rotor").unwrap();
    let expected = std::f64::consts::TAU * speed() / (6.0 * 0.3);
    assert!((qd[rotor] - expected).abs() < 1e-12);
    assert!(
        (q[rotor] - expected * 1.0).abs() < 1e-12,
        "one second after the start"
    );
    assert_eq!(
        planter.scheduled_joints(4.0).0[rotor],
        0.0,
        "still before 5 s"
    );
    // The resolved table goes back to TOML and reads the same.
    let again: MechanismConfig =
        toml::from_str(&toml::to_string(&scenario.mechanism).unwrap()).unwrap();
    assert_eq!(again, scenario.mechanism);
}

#[test]
fn unknown_keys_are_refused_by_name() {
    let text = edited("speed_kmh = 1.25", "speed_kmph = 1.25");
    let err = toml::from_str::<MechanismConfig>(&text)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("speed_kmph"), "{err}");
    let err = toml::from_str::<MechanismConfig>("rotor = \"rotor\"\n")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("unknown field `rotor`"), "{err}");
    let err = toml::from_str::<MechanismConfig>("[joints.rotor]\nmode = \"spinning\"\n")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("spinning"), "{err}");
}

#[test]
fn driver_tables_must_name_urdf_joints_and_cover_them() {
    let (field, message) =
        planter_error(&(planter_toml("kinematic", "", "") + "[joints.elbow]\nmode = \"free\"\n"));
    assert_eq!(field, "mechanism.joints.elbow");
    assert!(message.contains("no joint `elbow`"), "{message}");
    let (field, message) = planter_error(
        &(planter_toml("kinematic", "", "") + "[joints.cup0_tip]\nmode = \"free\"\n"),
    );
    assert_eq!(field, "mechanism.joints.cup0_tip");
    assert!(message.contains("fixed joint"), "{message}");
    let (field, message) = planter_error(&edited(
        "[joints.carriage]\nmode = \"kinematic\"\nspeed_kmh = 1.25\n",
        "",
    ));
    assert_eq!(field, "mechanism.joints.carriage", "{message}");
    assert!(message.contains("has no driver"), "{message}");
}

#[test]
fn schedules_are_checked_field_by_field() {
    let cases = [
        (
            edited("speed_kmh = 1.25", "rate_rpm = 10.0"),
            "mechanism.joints.carriage.rate_rpm",
            "prismatic",
        ),
        (
            edited("speed_kmh = 1.25", "speed_kmh = 1.25\nspeed_m_s = 0.3"),
            "mechanism.joints.carriage.speed_m_s",
            "one motion",
        ),
        (
            edited("radius_m = 0.286\n", ""),
            "mechanism.joints.rotor.radius_m",
            "needs the radius",
        ),
        (
            edited("lambda = 1.0", "lambda = -1.0"),
            "mechanism.joints.rotor.lambda",
            "positive",
        ),
        (
            edited("travel_joint = \"carriage\"", "travel_joint = \"rotor\""),
            "mechanism.joints.rotor.travel_joint",
            "not a prismatic",
        ),
        (
            edited("speed_kmh = 1.25", ""),
            "mechanism.joints.rotor.travel_joint",
            "constant speed",
        ),
        (
            edited("cam = \"duckbill\"", "cam = \"heart\""),
            "mechanism.joints.cup0_jaw_front.cam",
            "no cam `heart`",
        ),
        (
            edited("cam_joint = \"rotor\"", "cam_joint = \"carriage\""),
            "mechanism.joints.cup0_jaw_front.cam_joint",
            "not a revolute",
        ),
        (
            edited("[82.0, 0.0], [90.0, 13.0]", "[90.0, 0.0], [82.0, 13.0]"),
            "mechanism.cams.duckbill.profile",
            "increase",
        ),
        (
            edited("[155.0, 0.0]]", "[155.0, 0.0], [400.0, 0.0]]"),
            "mechanism.cams.duckbill.profile",
            "one turn",
        ),
        (
            edited("lambda = 1.0\n", "lambda = 1.0\ninitial_m = 0.1\n"),
            "mechanism.joints.rotor.initial_m",
            "prismatic",
        ),
        (
            edited("rotor_joint = \"rotor\"", "rotor_joint = \"carriage\""),
            "mechanism.rotor_joint",
            "not a revolute",
        ),
        (
            edited("\"cup0_tip\"", "\"cup9_tip\""),
            "mechanism.tips[0]",
            "no link `cup9_tip`",
        ),
        (
            edited(
                "root_xyz_m = [0.0, 0.0, 0.5]",
                "root_xyz_m = [0.0, nan, 0.5]",
            ),
            "mechanism.root_xyz_m",
            "finite",
        ),
        (
            edited(
                "mode = \"kinematic\"\nspeed_kmh",
                "mode = \"kinematic\"\nstiffness_n_per_m = 5.0\nspeed_kmh",
            ),
            "mechanism.joints.carriage.stiffness_n_per_m",
            "no motor gains",
        ),
    ];
    for (text, expected_field, expected_message) in cases {
        let (field, message) = planter_error(&text);
        assert_eq!(field, expected_field, "{message}");
        assert!(message.contains(expected_message), "{field}: {message}");
    }
}

#[test]
fn motor_and_free_drivers_are_checked() {
    let jaw = "[joints.cup0_jaw_front]\nmode = \"motor\"\ncam = \"duckbill\"\ncam_joint = \"rotor\"\nphase_deg = 0\n";
    let (field, message) = planter_error(&planter_toml("motor", "", ""));
    assert_eq!(
        field,
        "mechanism.joints.cup0_jaw_front.stiffness_nm_per_rad"
    );
    assert!(message.contains("needs its stiffness"), "{message}");
    let (field, _) = planter_error(&planter_toml("motor", "stiffness_nm_per_rad = -3.0", ""));
    assert_eq!(
        field,
        "mechanism.joints.cup0_jaw_front.stiffness_nm_per_rad"
    );
    // A free joint follows no schedule.
    let (field, message) = planter_error(&planter_toml("free", "", ""));
    assert_eq!(field, "mechanism.joints.cup0_jaw_front.cam");
    assert!(message.contains("free joint"), "{message}");
    // A kinematic jaw on a free cup has no parent pose to follow.
    let (field, message) = planter_error(&planter_toml(
        "kinematic",
        "",
        "[joints.cup0_hanger]\nmode = \"free\"\n",
    ));
    assert_eq!(field, "mechanism.joints.cup0_jaw_front.mode");
    assert!(message.contains("moves dynamically"), "{message}");
    // A mimic of a free joint needs a table of its own.
    let text = planter_toml("kinematic", "", "").replacen(
        &jaw.replace("motor", "kinematic"),
        "[joints.cup0_jaw_front]\nmode = \"free\"\n",
        1,
    );
    let (field, message) = planter_error(&text);
    assert_eq!(field, "mechanism.joints.cup0_jaw_rear");
    assert!(message.contains("free"), "{message}");
    // A mimic joint's target comes from its leader.
    let (field, message) = planter_error(
        &(planter_toml("kinematic", "", "")
            + "[joints.cup0_jaw_rear]\nmode = \"kinematic\"\nrate_rad_s = 1.0\n"),
    );
    assert_eq!(field, "mechanism.joints.cup0_jaw_rear.rate_rad_s");
    assert!(message.contains("mimics `cup0_jaw_front`"), "{message}");
}

#[test]
fn error_messages_start_with_the_field() {
    let (field, message) = planter_error(&edited("lambda = 1.0", "lambda = 0.0"));
    let shown = MechanismError::Config {
        field: field.clone(),
        message,
    }
    .to_string();
    assert!(
        shown.starts_with("mechanism.joints.rotor.lambda: "),
        "{shown}"
    );
    let unknown = kinematic_planter()
        .link_index("cup7")
        .err()
        .unwrap()
        .to_string();
    assert!(unknown.contains("no link named `cup7`"), "{unknown}");
}

#[test]
fn speeds_and_rates_convert_from_the_units_in_their_names() {
    let rate_of = |carriage: &str, rotor: &str| {
        let text = planter_toml("kinematic", "", "")
            .replace("speed_kmh = 1.25", carriage)
            .replace(
                "lambda = 1.0\nradius_m = 0.286\ntravel_joint = \"carriage\"",
                rotor,
            );
        let planter = planter(&text);
        let (_, qd) = planter.scheduled_joints(1.0);
        (
            qd[planter.joint_index("carriage").unwrap()],
            qd[planter.joint_index("rotor").unwrap()],
        )
    };
    let (v, w) = rate_of("speed_kmh = 3.6", "rate_rpm = 60.0");
    assert!((v - 1.0).abs() < 1e-15 && (w - std::f64::consts::TAU).abs() < 1e-15);
    let (v, w) = rate_of("speed_m_s = 0.5", "rate_rad_s = 2.0");
    assert!(v == 0.5 && w == 2.0);
    // λ = R ω / v.
    let (v, w) = rate_of(
        "speed_m_s = 0.5",
        "lambda = 1.1\nradius_m = 0.25\ntravel_joint = \"carriage\"",
    );
    assert!((0.25 * w / v - 1.1).abs() < 1e-14);
    // Initial positions in degrees and metres, held until the start.
    let text = planter_toml("kinematic", "", "")
        .replace(
            "speed_kmh = 1.25",
            "speed_m_s = 0.5\ninitial_m = 0.2\nstart_time_s = 2.0",
        )
        .replace(
            "lambda = 1.0\nradius_m = 0.286\ntravel_joint = \"carriage\"",
            "rate_rad_s = 1.0\ninitial_deg = 90.0\nstart_time_s = 2.0",
        );
    let planter = planter(&text);
    let (q, qd) = planter.scheduled_joints(1.0);
    let (carriage, rotor) = (
        planter.joint_index("carriage").unwrap(),
        planter.joint_index("rotor").unwrap(),
    );
    assert_eq!((q[carriage], qd[carriage]), (0.2, 0.0));
    assert!((q[rotor] - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && qd[rotor] == 0.0);
    let (q, _) = planter.scheduled_joints(3.0);
    assert!((q[carriage] - 0.7).abs() < 1e-15);
    assert!((q[rotor] - std::f64::consts::FRAC_PI_2 - 1.0).abs() < 1e-15);
}
