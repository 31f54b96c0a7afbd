"""Writes models/duckbill-planter.urdf and models/meshes/jaw-cheek.stl.

A duckbill (hanging-cup) rotary planter: a carriage travelling along +x, a rotor
turning about +y (the way a wheel rolling forward turns), six cups hanging from it at
R = 0.286 m and kept upright by hanger joints that mimic the rotor with multiplier -1, and two
jaws under each cup, the rear one a mimic of the front one with multiplier -1.

The inertias are computed here exactly from the solid geometry (each part as a closed
polyhedron, by the divergence theorem), scaled to the stated masses, so the URDF's numbers
and shapes agree. Run it with `python3 models/duckbill-planter.py` from the repository root;
it needs nothing beyond the standard library.
"""

import math

# ---- dimensions (m) and masses (kg) ---------------------------------------------------------
R = 0.286            # hanger pivot radius on the rotor
Z = 6                # cups
WALL = 0.004         # wall and jaw thickness: thicker than a 2 mm particle diameter
CUP_INNER = 0.056    # inner width of the square cup tube (the 40 mm pot top fits)
CUP_TOP = -0.010     # tube top below the pivot
CUP_BOTTOM = -0.120  # tube bottom (jaw hinge level) below the pivot
JAW_LENGTH = 0.120   # hinge to tip, along the jaw plate
CUP_MASS = 0.5
JAW_MASS = 0.2
ROTOR_DISC_RADIUS = 0.300
ROTOR_DISC_THICKNESS = 0.008
ROTOR_DISC_Y = 0.060
ROTOR_DISC_MASS = 2.2
ROTOR_SHAFT_RADIUS = 0.020
ROTOR_SHAFT_LENGTH = 0.128
ROTOR_SHAFT_MASS = 0.6
FRAME_MASS = 40.0
FRAME_BOX = (0.8, 0.6, 0.3)

HALF_OUTER = CUP_INNER / 2 + WALL          # 0.032
HINGE_X = CUP_INNER / 2 + WALL / 2         # 0.030, the centre line of the front wall
JAW_DROP = math.sqrt(JAW_LENGTH**2 - HINGE_X**2)
TIP_Z = CUP_BOTTOM - JAW_DROP


# ---- small vector functions ------------------------------------------------------------------
def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return sum(a[i] * b[i] for i in range(3))


def rot_y(angle, v):
    c, s = math.cos(angle), math.sin(angle)
    return [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]]


# ---- closed polyhedra -----------------------------------------------------------------------
def box_mesh(centre, size, pitch=0.0):
    """A box of `size`, rotated by `pitch` about y, centred at `centre`: (vertices, triangles)."""
    hx, hy, hz = (s / 2 for s in size)
    corners = [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    vertices = [[c + o for c, o in zip(rot_y(pitch, p), centre)] for p in corners]
    # index = 4*(sx>0) + 2*(sy>0) + (sz>0); faces wound outward
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = []
    for a, b, c, d in quads:
        triangles += [(a, b, c), (a, c, d)]
    return vertices, triangles


def prism_mesh(triangle_xz, half_thickness):
    """A triangle in the x-z plane extruded along y by +-half_thickness."""
    (x0, z0), (x1, z1), (x2, z2) = triangle_xz
    vertices = [[x, y, z] for y in (-half_thickness, half_thickness) for x, z in triangle_xz]
    triangles = [(0, 1, 2), (3, 5, 4), (0, 3, 4), (0, 4, 1), (1, 4, 5), (1, 5, 2), (2, 5, 3), (2, 3, 0)]
    # orient every face outward from the centroid
    centroid = [sum(v[i] for v in vertices) / 6 for i in range(3)]
    oriented = []
    for a, b, c in triangles:
        n = cross(sub(vertices[b], vertices[a]), sub(vertices[c], vertices[a]))
        if dot(n, sub(vertices[a], centroid)) < 0:
            b, c = c, b
        oriented.append((a, b, c))
    return vertices, oriented


def volume_properties(vertices, triangles):
    """Volume, centroid and the second-moment matrix about the origin of a closed mesh."""
    canonical = [[2, 1, 1], [1, 2, 1], [1, 1, 2]]
    volume = 0.0
    first = [0.0, 0.0, 0.0]
    second = [[0.0] * 3 for _ in range(3)]
    for a, b, c in triangles:
        va, vb, vc = vertices[a], vertices[b], vertices[c]
        det = dot(va, cross(vb, vc))
        volume += det / 6
        for i in range(3):
            first[i] += det / 24 * (va[i] + vb[i] + vc[i])
        cols = [va, vb, vc]
        for i in range(3):
            for j in range(3):
                second[i][j] += det / 120 * sum(
                    cols[p][i] * canonical[p][q] * cols[q][j] for p in range(3) for q in range(3)
                )
    return volume, first, second


def inertial(parts, mass):
    """Mass-scaled centre of mass and inertia (about it) of the union of disjoint parts."""
    volume = 0.0
    first = [0.0] * 3
    second = [[0.0] * 3 for _ in range(3)]
    for vertices, triangles in parts:
        v, f, s = volume_properties(vertices, triangles)
        volume += v
        first = [first[i] + f[i] for i in range(3)]
        second = [[second[i][j] + s[i][j] for j in range(3)] for i in range(3)]
    density = mass / volume
    com = [f / volume for f in first]
    # second moment about the centre of mass, then inertia = trace * 1 - second
    central = [[density * (second[i][j] - volume * com[i] * com[j]) for j in range(3)] for i in range(3)]
    trace = central[0][0] + central[1][1] + central[2][2]
    inertia = [[(trace if i == j else 0.0) - central[i][j] for j in range(3)] for i in range(3)]
    return com, inertia


def cylinder_y_inertia(mass, radius, length, y):
    """Inertia about the origin-level axes of a solid cylinder along y centred at (0, y, 0)."""
    iyy = 0.5 * mass * radius**2
    ixx = mass * (3 * radius**2 + length**2) / 12 + mass * y**2
    return ixx, iyy


# ---- parts ----------------------------------------------------------------------------------
CHEEK_TRIANGLE = [(0.0, 0.0), (-HINGE_X, 0.0), (-HINGE_X, -JAW_DROP)]
JAW_DIRECTION = [-HINGE_X / JAW_LENGTH, 0.0, -JAW_DROP / JAW_LENGTH]
JAW_OUTWARD = [JAW_DROP / JAW_LENGTH, 0.0, -HINGE_X / JAW_LENGTH]
PLATE_PITCH = math.atan2(JAW_DIRECTION[0], JAW_DIRECTION[2])
PLATE_CENTRE = [JAW_DIRECTION[i] * JAW_LENGTH / 2 + JAW_OUTWARD[i] * WALL / 2 for i in range(3)]
PLATE_SIZE = (WALL, 2 * HALF_OUTER, JAW_LENGTH)
CHEEK_Y = CUP_INNER / 2 + WALL / 2


def front_jaw_parts():
    plate = box_mesh(PLATE_CENTRE, PLATE_SIZE, PLATE_PITCH)
    cheeks = []
    for y in (-CHEEK_Y, CHEEK_Y):
        v, t = prism_mesh(CHEEK_TRIANGLE, WALL / 2)
        cheeks.append(([[p[0], p[1] + y, p[2]] for p in v], t))
    return [plate] + cheeks


TUBE_HEIGHT = CUP_TOP - CUP_BOTTOM
TUBE_Z = (CUP_TOP + CUP_BOTTOM) / 2
CUP_WALLS = [
    ((HINGE_X, 0.0, TUBE_Z), (WALL, 2 * HALF_OUTER, TUBE_HEIGHT)),
    ((-HINGE_X, 0.0, TUBE_Z), (WALL, 2 * HALF_OUTER, TUBE_HEIGHT)),
    ((0.0, CHEEK_Y, TUBE_Z), (CUP_INNER, WALL, TUBE_HEIGHT)),
    ((0.0, -CHEEK_Y, TUBE_Z), (CUP_INNER, WALL, TUBE_HEIGHT)),
]


# ---- writing --------------------------------------------------------------------------------
def f(x):
    # round-off of the exact sums (1e-18 where the answer is 0) is written as 0
    text = f"{0.0 if abs(x) < 1e-12 else x:.9g}"
    return "0" if text in ("-0", "0") else text


def vec(v):
    return " ".join(f(x) for x in v)


def inertial_xml(com, inertia, mass, indent):
    pad = " " * indent
    i = inertia
    return (
        f"{pad}<inertial>\n"
        f'{pad}  <origin xyz="{vec(com)}" rpy="0 0 0"/>\n'
        f'{pad}  <mass value="{f(mass)}"/>\n'
        f'{pad}  <inertia ixx="{f(i[0][0])}" ixy="{f(i[0][1])}" ixz="{f(i[0][2])}" '
        f'iyy="{f(i[1][1])}" iyz="{f(i[1][2])}" izz="{f(i[2][2])}"/>\n'
        f"{pad}</inertial>\n"
    )


def box_collision(name, centre, size, pitch, indent):
    pad = " " * indent
    return (
        f'{pad}<collision name="{name}">\n'
        f'{pad}  <origin xyz="{vec(centre)}" rpy="0 {f(pitch)} 0"/>\n'
        f'{pad}  <geometry><box size="{vec(size)}"/></geometry>\n'
        f"{pad}</collision>\n"
    )


def cheek_collision(name, y, mirror, indent):
    pad = " " * indent
    scale = "-1 1 1" if mirror else "1 1 1"
    return (
        f'{pad}<collision name="{name}">\n'
        f'{pad}  <origin xyz="0 {f(y)} 0" rpy="0 0 0"/>\n'
        f'{pad}  <geometry><mesh filename="meshes/jaw-cheek.stl" scale="{scale}"/></geometry>\n'
        f"{pad}</collision>\n"
    )


def jaw_link(name, mirror):
    sign = -1.0 if mirror else 1.0
    com, inertia = inertial(front_jaw_parts(), JAW_MASS)
    if mirror:
        # mirroring x flips the sign of the x coordinate of the centre and of ixy, ixz
        com = [-com[0], com[1], com[2]]
        inertia = [[inertia[i][j] * (-1 if (i == 0) != (j == 0) else 1) for j in range(3)] for i in range(3)]
    out = f'  <link name="{name}">\n'
    out += inertial_xml(com, inertia, JAW_MASS, 4)
    centre = [sign * PLATE_CENTRE[0], PLATE_CENTRE[1], PLATE_CENTRE[2]]
    out += box_collision("plate", centre, PLATE_SIZE, sign * PLATE_PITCH, 4)
    out += cheek_collision("cheek_left", CHEEK_Y, mirror, 4)
    out += cheek_collision("cheek_right", -CHEEK_Y, mirror, 4)
    return out + "  </link>\n"


def write_stl(path, vertices, triangles):
    with open(path, "w") as out:
        out.write("solid jaw_cheek\n")
        for a, b, c in triangles:
            n = cross(sub(vertices[b], vertices[a]), sub(vertices[c], vertices[a]))
            length = math.sqrt(dot(n, n))
            out.write(f"  facet normal {vec([x / length for x in n])}\n    outer loop\n")
            for k in (a, b, c):
                out.write(f"      vertex {vec(vertices[k])}\n")
            out.write("    endloop\n  endfacet\n")
        out.write("endsolid jaw_cheek\n")


def main():
    cheek_vertices, cheek_triangles = prism_mesh(CHEEK_TRIANGLE, WALL / 2)
    write_stl("models/meshes/jaw-cheek.stl", cheek_vertices, cheek_triangles)

    disc_ixx, disc_iyy = cylinder_y_inertia(ROTOR_DISC_MASS, ROTOR_DISC_RADIUS, ROTOR_DISC_THICKNESS, ROTOR_DISC_Y)
    shaft_ixx, shaft_iyy = cylinder_y_inertia(ROTOR_SHAFT_MASS, ROTOR_SHAFT_RADIUS, ROTOR_SHAFT_LENGTH, 0.0)
    rotor_mass = 2 * ROTOR_DISC_MASS + ROTOR_SHAFT_MASS
    rotor_ixx = 2 * disc_ixx + shaft_ixx
    rotor_iyy = 2 * disc_iyy + shaft_iyy
    fx, fy, fz = FRAME_BOX
    cup_com, cup_inertia = inertial([box_mesh(c, s) for c, s in CUP_WALLS], CUP_MASS)

    out = '<?xml version="1.0"?>\n'
    out += "<!-- Written by models/duckbill-planter.py: edit that script, not this file.\n"
    out += "     Duckbill (hanging-cup) rotary planter. Frames: x forward (travel),\n"
    out += "     y across (rotor axis), z up; the frame link's origin is on the rotor axis.\n"
    out += f"     Cups: {Z} at R = {R} m, mount angle 60 deg * k (cup 0 in front of the axis at rotor\n"
    out += "     angle 0, the lowest point at 90 deg). Hanger joints mimic the rotor with multiplier -1\n"
    out += "     so the cups translate without turning. Jaws hinge across the travel direction at the\n"
    out += f"     bottom of the cup tube; closed, they meet {f(-TIP_Z)} m below the pivot (the cup tip).\n"
    out += "     Positive joint positions open a front jaw; its rear twin mimics it with -1.\n"
    out += f"     Collision walls and jaws are solid and {WALL * 1000:.0f} mm thick, at least a particle's\n"
    out += "     diameter (r = 1-2 mm): a particle meets a face long before it could reach the far one,\n"
    out += "     and one that got inside is pushed back out through the nearer face. -->\n"
    out += '<robot name="duckbill_planter">\n'
    out += '  <link name="world"/>\n\n'
    out += '  <link name="frame">\n'
    out += inertial_xml([0, 0, 0], [[FRAME_MASS * (fy * fy + fz * fz) / 12, 0, 0], [0, FRAME_MASS * (fx * fx + fz * fz) / 12, 0], [0, 0, FRAME_MASS * (fx * fx + fy * fy) / 12]], FRAME_MASS, 4)
    out += "  </link>\n"
    out += '  <joint name="carriage" type="prismatic">\n'
    out += '    <parent link="world"/>\n    <child link="frame"/>\n'
    out += '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
    out += '    <limit lower="-50" upper="50" effort="5000" velocity="5"/>\n  </joint>\n\n'
    out += '  <link name="rotor">\n'
    out += inertial_xml([0, 0, 0], [[rotor_ixx, 0, 0], [0, rotor_iyy, 0], [0, 0, rotor_ixx]], rotor_mass, 4)
    for side, y in (("left", ROTOR_DISC_Y), ("right", -ROTOR_DISC_Y)):
        out += f'    <collision name="disc_{side}">\n'
        out += f'      <origin xyz="0 {f(y)} 0" rpy="{f(math.pi / 2)} 0 0"/>\n'
        out += f'      <geometry><cylinder radius="{f(ROTOR_DISC_RADIUS)}" length="{f(ROTOR_DISC_THICKNESS)}"/></geometry>\n'
        out += "    </collision>\n"
    out += '    <collision name="shaft">\n'
    out += f'      <origin xyz="0 0 0" rpy="{f(math.pi / 2)} 0 0"/>\n'
    out += f'      <geometry><cylinder radius="{f(ROTOR_SHAFT_RADIUS)}" length="{f(ROTOR_SHAFT_LENGTH)}"/></geometry>\n'
    out += "    </collision>\n  </link>\n"
    out += '  <joint name="rotor" type="continuous">\n'
    out += '    <parent link="frame"/>\n    <child link="rotor"/>\n'
    out += '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n'
    out += '    <limit effort="500" velocity="10"/>\n  </joint>\n'
    for k in range(Z):
        angle = 2 * math.pi * k / Z
        cup = f"cup{k}"
        out += f"\n  <!-- cup {k}: mounted at {360 * k // Z} deg -->\n"
        out += f'  <link name="{cup}">\n'
        out += inertial_xml(cup_com, cup_inertia, CUP_MASS, 4)
        for (centre, size), wall in zip(CUP_WALLS, ("front", "rear", "left", "right")):
            out += box_collision(f"wall_{wall}", centre, size, 0.0, 4)
        out += "  </link>\n"
        out += f'  <joint name="{cup}_hanger" type="continuous">\n'
        out += f'    <parent link="rotor"/>\n    <child link="{cup}"/>\n'
        out += f'    <origin xyz="{vec([R * math.cos(angle), 0, -R * math.sin(angle)])}" rpy="0 0 0"/>\n'
        out += '    <axis xyz="0 1 0"/>\n    <limit effort="50" velocity="10"/>\n'
        out += '    <mimic joint="rotor" multiplier="-1" offset="0"/>\n  </joint>\n'
        out += f'  <link name="{cup}_tip"/>\n'
        out += f'  <joint name="{cup}_tip" type="fixed">\n'
        out += f'    <parent link="{cup}"/>\n    <child link="{cup}_tip"/>\n'
        out += f'    <origin xyz="0 0 {f(TIP_Z)}" rpy="0 0 0"/>\n  </joint>\n'
        for jaw, mirror in (("front", False), ("rear", True)):
            name = f"{cup}_jaw_{jaw}"
            out += jaw_link(name, mirror)
            out += f'  <joint name="{name}" type="revolute">\n'
            out += f'    <parent link="{cup}"/>\n    <child link="{name}"/>\n'
            out += f'    <origin xyz="{f(-HINGE_X if mirror else HINGE_X)} 0 {f(CUP_BOTTOM)}" rpy="0 0 0"/>\n'
            out += '    <axis xyz="0 -1 0"/>\n'
            limits = ('lower="-0.35" upper="0"' if mirror else 'lower="0" upper="0.35"')
            out += f'    <limit {limits} effort="20" velocity="10"/>\n'
            if mirror:
                out += f'    <mimic joint="{cup}_jaw_front" multiplier="-1" offset="0"/>\n'
            out += "  </joint>\n"
    out += "</robot>\n"
    with open("models/duckbill-planter.urdf", "w") as urdf:
        urdf.write(out)


if __name__ == "__main__":
    main()
