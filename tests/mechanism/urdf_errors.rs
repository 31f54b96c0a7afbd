//! Malformed URDFs give errors that name the file and the element.

use crate::fixtures::*;
use dibble::mechanism::{Mechanism, MechanismConfig, MechanismError, UrdfModel};

/// A root link `world` and a link `arm` with mass.
fn links() -> String {
    format!(
        "<link name=\"world\"/><link name=\"arm\">{}</link>",
        inertial(0.2, [0.0; 3], [1e-4; 3])
    )
}

const REVOLUTE: &str =
    "<axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>";

/// The error of loading `body` inside `<robot>`, checked to name the file and `element`.
fn urdf_error(body: &str, element: &str) -> String {
    let text = format!("<robot name=\"bad\">{body}</robot>");
    let err = model(&text)
        .err()
        .unwrap_or_else(|| panic!("accepted:\n{text}"));
    let shown = err.to_string();
    let MechanismError::Urdf {
        file, element: at, ..
    } = &err
    else {
        panic!("{shown}")
    };
    assert_eq!(file, "test.urdf", "{shown}");
    assert!(at.contains(element), "`{shown}` should name {element}");
    assert!(shown.starts_with("test.urdf: "), "{shown}");
    shown
}

#[test]
fn a_joint_to_a_missing_parent_or_child_link() {
    let e = urdf_error(
        &format!("{}<joint name=\"j\" type=\"revolute\"><parent link=\"nowhere\"/><child link=\"arm\"/>{REVOLUTE}</joint>", links()),
        "<joint name=\"j\">",
    );
    assert!(e.contains("parent link `nowhere` is not defined"), "{e}");
    let e = urdf_error(
        &format!("{}<joint name=\"j\" type=\"revolute\"><parent link=\"world\"/><child link=\"hand\"/>{REVOLUTE}</joint>", links()),
        "<child link=\"hand\">",
    );
    assert!(e.contains("child link `hand` is not defined"), "{e}");
}

#[test]
fn joints_that_form_a_cycle() {
    let body = format!(
        "{}<link name=\"a\"/><link name=\"b\"/>\
         <joint name=\"j0\" type=\"fixed\"><parent link=\"world\"/><child link=\"arm\"/></joint>\
         <joint name=\"ab\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>\
         <joint name=\"ba\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint>",
        links()
    );
    let e = urdf_error(&body, "<joint name=");
    assert!(
        e.contains("form a cycle") && e.contains("`ab`") && e.contains("`ba`"),
        "{e}"
    );
}

#[test]
fn a_link_with_two_parents() {
    let body = format!(
        "{}<joint name=\"one\" type=\"fixed\"><parent link=\"world\"/><child link=\"arm\"/></joint>\
         <joint name=\"two\" type=\"fixed\"><parent link=\"world\"/><child link=\"arm\"/></joint>",
        links()
    );
    let e = urdf_error(&body, "<joint name=\"two\">");
    assert!(e.contains("already the child of joint `one`"), "{e}");
}

#[test]
fn two_roots() {
    let e = urdf_error(&links(), "<robot name=\"bad\">");
    assert!(
        e.contains("two roots") && e.contains("`world`") && e.contains("`arm`"),
        "{e}"
    );
}

#[test]
fn a_mesh_file_that_does_not_exist_or_is_not_closed() {
    let e = urdf_error(
        "<link name=\"world\"><collision><geometry><mesh filename=\"meshes/nothing.stl\"/></geometry></collision></link>",
        "<link name=\"world\"> <collision> #1",
    );
    assert!(
        e.contains("cannot read mesh file") && e.contains("nothing.stl"),
        "{e}"
    );
    // One facet is no solid.
    let dir =
        std::env::temp_dir().join(format!("dibble-mechanism-open-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("open.stl"),
        "solid open\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid open\n",
    )
    .unwrap();
    let text = "<robot name=\"bad\"><link name=\"world\"><collision name=\"lid\"><geometry><mesh filename=\"open.stl\"/></geometry></collision></link></robot>";
    let e = UrdfModel::parse(text, "open.urdf", &dir)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("<collision name=\"lid\">") && e.contains("not a closed surface"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_positive_mass_or_inertia() {
    let arm = |inertial: &str| format!("<link name=\"arm\">{inertial}</link>");
    let e = urdf_error(
        &arm(&inertial(-1.0, [0.0; 3], [1e-4; 3])),
        "<link name=\"arm\"> <inertial> <mass>",
    );
    assert!(e.contains("must be positive"), "{e}");
    let e = urdf_error(
        &arm(&inertial(0.0, [0.0; 3], [1e-4; 3])),
        "<link name=\"arm\"> <inertial> <mass>",
    );
    assert!(e.contains("mass is 0"), "{e}");
    let e = urdf_error(
        &arm(&inertial(1.0, [0.0; 3], [1e-4, 0.0, 1e-4])),
        "<link name=\"arm\"> <inertial> <inertia>",
    );
    assert!(e.contains("positive definite"), "{e}");
    let e = urdf_error(
        &arm(&inertial(1.0, [0.0; 3], [1e-4, -1e-4, 1e-4])),
        "<inertia>",
    );
    assert!(e.contains("positive definite"), "{e}");
}

#[test]
fn a_massless_link_that_would_move_dynamically() {
    // No <inertial> at all is a massless frame: fine when kinematic, refused when free.
    let text = one_joint_urdf("continuous", "<axis xyz=\"0 1 0\"/>", "");
    let free: MechanismConfig = config("[joints.pivot]\nmode = \"free\"\n");
    let err = Mechanism::from_model(model(&text).unwrap(), &free)
        .err()
        .unwrap();
    let shown = err.to_string();
    assert!(matches!(err, MechanismError::Urdf { .. }), "{shown}");
    assert!(
        shown.starts_with("test.urdf: <link name=\"arm\"> <inertial>") && shown.contains("no mass"),
        "{shown}"
    );
    let kinematic: MechanismConfig =
        config("[joints.pivot]\nmode = \"kinematic\"\nrate_rad_s = 1.0\n");
    assert!(Mechanism::from_model(model(&text).unwrap(), &kinematic).is_ok());
}

#[test]
fn unsupported_joint_types() {
    for kind in ["floating", "planar"] {
        let e = urdf_error(
            &format!("{}<joint name=\"loose\" type=\"{kind}\"><parent link=\"world\"/><child link=\"arm\"/></joint>", links()),
            "<joint name=\"loose\">",
        );
        assert!(
            e.contains(&format!("type `{kind}` is not supported")),
            "{e}"
        );
    }
}

#[test]
fn a_mimic_of_an_unknown_joint_or_of_itself() {
    let e = urdf_error(
        &format!(
            "{}<joint name=\"j\" type=\"revolute\"><parent link=\"world\"/><child link=\"arm\"/>{REVOLUTE}<mimic joint=\"ghost\" multiplier=\"-1\"/></joint>",
            links()
        ),
        "<joint name=\"j\"> <mimic joint=\"ghost\">",
    );
    assert!(
        e.contains("mimics joint `ghost`, which is not defined"),
        "{e}"
    );
    let e = urdf_error(
        &format!(
            "{}<link name=\"b\">{}</link>\
             <joint name=\"a\" type=\"revolute\"><parent link=\"world\"/><child link=\"arm\"/>{REVOLUTE}<mimic joint=\"b\"/></joint>\
             <joint name=\"b\" type=\"revolute\"><parent link=\"arm\"/><child link=\"b\"/>{REVOLUTE}<mimic joint=\"a\"/></joint>",
            links(),
            inertial(0.1, [0.0; 3], [1e-4; 3])
        ),
        "<mimic>",
    );
    assert!(e.contains("in a circle"), "{e}");
}

#[test]
fn other_malformed_joints() {
    let e = urdf_error(
        &format!("{}<joint name=\"j\" type=\"revolute\"><parent link=\"world\"/><child link=\"arm\"/><axis xyz=\"0 1 0\"/></joint>", links()),
        "<joint name=\"j\"> <limit>",
    );
    assert!(e.contains("lower < upper"), "{e}");
    let e = urdf_error(
        &format!("{}<joint name=\"j\" type=\"continuous\"><parent link=\"world\"/><child link=\"arm\"/><axis xyz=\"0 0 0\"/></joint>", links()),
        "<joint name=\"j\"> <axis>",
    );
    assert!(e.contains("non-zero"), "{e}");
    let e = urdf_error("<link name=\"a\"/><link name=\"a\"/>", "<link name=\"a\">");
    assert!(e.contains("defined twice"), "{e}");
    let e = urdf_error("<link name=\"a\"><collision><geometry><box size=\"0.1 0 0.1\"/></geometry></collision></link>", "<collision> #1");
    assert!(e.contains("must be positive"), "{e}");
}

#[test]
fn unreadable_files_are_named() {
    let missing = root_dir().join("models/no-such-planter.urdf");
    let e = UrdfModel::load(&missing).err().unwrap().to_string();
    assert!(
        e.contains("no-such-planter.urdf") && e.contains("cannot read"),
        "{e}"
    );
    let e = UrdfModel::parse(
        "<robot name=\"x\"><link></robot>",
        "broken.urdf",
        root_dir(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.starts_with("broken.urdf: not a readable URDF"), "{e}");
}

#[test]
fn the_planter_loads() {
    let model = UrdfModel::load(&root_dir().join("models/duckbill-planter.urdf")).unwrap();
    assert_eq!(model.links.len(), 2 + 1 + 6 * 4);
    assert_eq!(model.joints.len(), 2 + 6 * 4);
    assert_eq!(model.links[model.root].name, "world");
    let mimics = model.joints.iter().filter(|j| j.mimic.is_some()).count();
    assert_eq!(mimics, 12, "six hangers and six rear jaws mimic");
    let jaw = &model.links[model.link_index("cup0_jaw_front").unwrap()];
    let mass = jaw.inertial.unwrap().mass;
    assert!((mass - 0.2).abs() < 1e-12);
    let cup = &model.links[model.link_index("cup0").unwrap()];
    assert!((0.4..=0.6).contains(&cup.inertial.unwrap().mass));
}
