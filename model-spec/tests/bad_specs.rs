//! Table of bad specs, each with the exact list of errors it must produce
//! (`file:line:column: field: message`). The whole list is compared, so a
//! missing or an extra error fails the case.

use tros_spec::parse;

struct Case {
    file: &'static str,
    text: &'static str,
    errors: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        file: "syntax.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]
name = "ball"
"#,
        errors: &[
            "syntax.toml:4:7: toml: invalid TOML: invalid table header; expected `.`, `]]`",
        ],
    },
    Case {
        file: "syntax-value.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[solver]
t_end = 1.0.0
"#,
        errors: &[
            "syntax-value.toml:5:12: toml: invalid TOML: expected newline, `#`",
        ],
    },
    Case {
        file: "unknown-keys.toml",
        text: r#"[model]
name = "m"
dimensions = 2
colour = "red"
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
constraint = { line = [1.0, 0.0], speed = 2.0 }
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
length = 2.0
[solver]
t_end = 1.0
[plot]
"#,
        errors: &[
            "unknown-keys.toml:4:1: model.colour: unknown key; expected one of: name, dimensions, formulation",
            "unknown-keys.toml:12:35: node.ball.constraint.speed: unknown key; expected one of: line, plane",
            "unknown-keys.toml:21:1: tether.rope.length: unknown key; expected one of: name, from, to, elements, rest_length, young_modulus, area, axial_stiffness, density, mass_per_length, law, deployer",
            "unknown-keys.toml:24:2: plot: unknown key; expected one of: model, gravity, body, anchor, node, tether, force, initial, solver, output",
        ],
    },
    Case {
        file: "wrong-types.toml",
        text: r#"[model]
name = 7
dimensions = 2
[[anchor]]
name = "pin"
position = "origin"
[[node]]
name = "ball"
mass = "heavy"
position = [2.0, "zero"]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = "two"
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
law = 1
[solver]
t_end = 1.0
[output]
plots = "yes"
"#,
        errors: &[
            "wrong-types.toml:2:8: model.name: expected a string, found 7",
            "wrong-types.toml:6:12: anchor.pin.position: expected an array of 2 numbers, found \"origin\"",
            "wrong-types.toml:9:8: node.ball.mass: expected a number >= 0, found \"heavy\"",
            "wrong-types.toml:10:18: node.ball.position[1]: expected a number, found \"zero\"",
            "wrong-types.toml:15:12: tether.rope.elements: expected an integer >= 1, found \"two\"",
            "wrong-types.toml:19:7: tether.rope.law: expected one of: \"bilateral\", \"tension-only\", found 1",
            "wrong-types.toml:23:9: output.plots: expected true or false, found \"yes\"",
        ],
    },
    Case {
        file: "vector-length.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[gravity]
uniform = [-9.8]
[[anchor]]
name = "pin"
position = [0.0, 0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
velocity = [0.0, 1.0, 0.0]
[[force]]
node = "ball"
value = []
[solver]
t_end = 1.0
"#,
        errors: &[
            "vector-length.toml:5:11: gravity.uniform: expected an array of 2 numbers (dimensions = 2), found 1 number",
            "vector-length.toml:8:12: anchor.pin.position: expected an array of 2 numbers (dimensions = 2), found 3 numbers",
            "vector-length.toml:13:12: node.ball.velocity: expected an array of 2 numbers (dimensions = 2), found 3 numbers",
            "vector-length.toml:16:9: force[0].value: expected an array of 2 numbers (dimensions = 2), found 0 numbers",
        ],
    },
    Case {
        file: "tether-numbers.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 0
rest_length = 0.0
young_modulus = -1.6e9
area = 0
density = -1.0
[solver]
t_end = 1.0
"#,
        errors: &[
            "tether-numbers.toml:15:12: tether.rope.elements: expected an integer >= 1, found 0",
            "tether-numbers.toml:16:15: tether.rope.rest_length: expected a number > 0, found 0.0",
            "tether-numbers.toml:17:17: tether.rope.young_modulus: expected a number > 0, found -1.6e9",
            "tether-numbers.toml:18:8: tether.rope.area: expected a number > 0, found 0",
            "tether-numbers.toml:19:11: tether.rope.density: expected a number > 0, found -1.0",
        ],
    },
    Case {
        file: "negative-mass.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = -5.0
position = [2.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "negative-mass.toml:6:8: node.ball.mass: expected a number >= 0, found -5.0",
        ],
    },
    Case {
        file: "duplicates.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "pin"
mass = 1.0
position = [1.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "ball"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
"#,
        errors: &[
            "duplicates.toml:8:8: node.pin.name: duplicate name: \"pin\" is already the name of the anchor on line 5",
            "duplicates.toml:16:8: tether.ball.name: duplicate name: \"ball\" is already the name of the node on line 12",
        ],
    },
    Case {
        file: "tether-ends.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "peg"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[[tether]]
name = "loop"
from = "ball"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
"#,
        errors: &[
            "tether-ends.toml:13:8: tether.rope.from: no anchor or node is named \"peg\"; known: pin, ball",
            "tether-ends.toml:22:6: tether.loop.to: expected a point other than `from`: the tether would join \"ball\" to itself",
        ],
    },
    Case {
        file: "stiffness-and-mass-ways.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "both"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
young_modulus = 1e9
area = 1e-4
axial_stiffness = 100.0
density = 1000.0
mass_per_length = 0.5
[[tether]]
name = "neither"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
[solver]
t_end = 1.0
"#,
        errors: &[
            "stiffness-and-mass-ways.toml:19:1: tether.both.axial_stiffness: expected either young_modulus (with area) or axial_stiffness, not both",
            "stiffness-and-mass-ways.toml:21:1: tether.both.mass_per_length: expected either density (with area) or mass_per_length, not both",
            "stiffness-and-mass-ways.toml:22:1: tether.neither.axial_stiffness: missing; expected young_modulus (with area) or axial_stiffness (EF, N)",
            "stiffness-and-mass-ways.toml:22:1: tether.neither.mass_per_length: missing; expected density (with area) or mass_per_length (kg/m)",
        ],
    },
    Case {
        file: "area.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "needs"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
young_modulus = 1e9
mass_per_length = 0.5
[[tether]]
name = "unused"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
area = 1e-4
[solver]
t_end = 1.0
"#,
        errors: &[
            "area.toml:11:1: tether.needs.area: missing; expected a number > 0 (m²): young_modulus needs it",
            "area.toml:27:1: tether.unused.area: unused: area goes with young_modulus or density",
        ],
    },
    Case {
        file: "forces.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[force]]
node = "pin"
value = [1.0, 0.0]
[[force]]
node = "tug"
value = [1.0, 0.0]
[[force]]
value = [1.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "forces.toml:12:8: force[0].node: expected a node: \"pin\" is an anchor; forces act on nodes",
            "forces.toml:15:8: force[1].node: no node is named \"tug\"; known nodes: ball",
            "forces.toml:17:1: force[2].node: missing; expected a string",
        ],
    },
    Case {
        file: "constraints.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "a"
mass = 1.0
position = [0.0, 0.0]
constraint = { line = [0.0, 0.0] }
[[node]]
name = "b"
mass = 1.0
position = [1.0, 0.0]
constraint = { plane = [0.0, 1.0] }
[[node]]
name = "c"
mass = 1.0
position = [2.0, 0.0]
constraint = "pinned"
[[node]]
name = "d"
mass = 1.0
position = [3.0, 0.0]
constraint = { line = [1.0, 0.0], plane = [0.0, 1.0] }
[[node]]
name = "e"
mass = 1.0
position = [4.0, 0.0]
velocity = [1.0, 0.0]
constraint = "fixed"
[solver]
t_end = 1.0
"#,
        errors: &[
            "constraints.toml:8:23: node.a.constraint.line: expected a nonzero direction, found [0.0, 0.0]",
            "constraints.toml:13:16: node.b.constraint.plane: a plane constraint needs dimensions = 3; expected { line = [dx, dy] } in 2D",
            "constraints.toml:18:14: node.c.constraint: expected \"fixed\", { line = [direction] } or { plane = [normal] }, found \"pinned\"",
            "constraints.toml:23:35: node.d.constraint.plane: expected one of line or plane, not both",
            "constraints.toml:28:12: node.e.velocity: expected zero velocity: a fixed node cannot move",
        ],
    },
    Case {
        file: "no-dof.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[anchor]]
name = "pin"
position = [0.0, 0.0, 0.0]
[[node]]
name = "post"
mass = 1.0
position = [2.0, 0.0, 0.0]
constraint = "fixed"
[[tether]]
name = "rope"
from = "pin"
to = "post"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
"#,
        errors: &[
            "no-dof.toml:1:1: model: the model has no degrees of freedom: expected at least one node or tether interior that is not fixed",
        ],
    },
    Case {
        file: "held.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[initial]
state = "static"
held = ["pin", "ghost", 3, "ball"]
[solver]
t_end = 1.0
"#,
        errors: &[
            "held.toml:13:9: initial.held[0]: expected a node: \"pin\" is an anchor; only nodes can be held",
            "held.toml:13:16: initial.held[1]: no node is named \"ghost\"; known nodes: ball",
            "held.toml:13:25: initial.held[2]: expected a string, found 3",
        ],
    },
    Case {
        file: "held-as-given.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[initial]
held = ["ball"]
[solver]
t_end = 1.0
"#,
        errors: &[
            "held-as-given.toml:9:1: initial.held: unused: held goes with state = \"static\"",
        ],
    },
    Case {
        file: "output.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[solver]
t_end = 12.0
[output]
interval = -0.5
shape_times = [0.0, 12.0, 12.5, -1.0]
"#,
        errors: &[
            "output.toml:11:12: output.interval: expected a number > 0, found -0.5",
            "output.toml:12:27: output.shape_times[2]: expected a time in [0, t_end] = [0, 12], found 12.5",
            "output.toml:12:33: output.shape_times[3]: expected a time in [0, t_end] = [0, 12], found -1.0",
        ],
    },
    Case {
        file: "output-nodes.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[anchor]]
name = "hook"
position = [4.0, 0.0]
[[node]]
name = "payload"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "cable"
from = "pin"
to = "payload"
elements = 4
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[[tether]]
name = "rope"
from = "hook"
to = "payload"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
[output]
nodes = ["payload", "payloda", "cable[4]", "cable[x]", 3, "cable[0]", "rope[1]", "cable[2]", "rope"]
interior_stride = 0
"#,
        errors: &[
            "output-nodes.toml:33:21: output.nodes[1]: no point or tether is named \"payloda\"; expected an anchor, node, body attachment <body>.<attachment>, tether (all its points) or interior node <tether>[k]; known: pin, hook, payload, cable, cable[1] … cable[3], rope",
            "output-nodes.toml:33:32: output.nodes[2]: tether cable has the interior nodes cable[1] … cable[3]; found \"cable[4]\" (\"cable[4]\" is its `to` end: name it \"payload\")",
            "output-nodes.toml:33:44: output.nodes[3]: tether cable has the interior nodes cable[1] … cable[3]; found \"cable[x]\"",
            "output-nodes.toml:33:56: output.nodes[4]: expected a string, found 3",
            "output-nodes.toml:33:59: output.nodes[5]: tether cable has the interior nodes cable[1] … cable[3]; found \"cable[0]\" (\"cable[0]\" is its `from` end: name it \"pin\")",
            "output-nodes.toml:33:71: output.nodes[6]: tether rope has no interior nodes (elements = 1); found \"rope[1]\" (\"rope[1]\" is its `to` end: name it \"payload\")",
            "output-nodes.toml:34:19: output.interior_stride: expected an integer >= 1, found 0",
        ],
    },
    Case {
        file: "output-nodes-types.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[solver]
t_end = 1.0
[output]
nodes = "ball"
interior_stride = 2.5
"#,
        errors: &[
            "output-nodes-types.toml:11:9: output.nodes: expected an array of point or tether names, found \"ball\"",
            "output-nodes-types.toml:12:19: output.interior_stride: expected an integer >= 1, found 2.5",
        ],
    },
    Case {
        // a wrong `elements` is reported once: its interior nodes are not
        // checked against it
        file: "output-nodes-unknown-tether-size.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "payload"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "cable"
from = "pin"
to = "payload"
elements = 0
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
[output]
nodes = ["cable[7]"]
"#,
        errors: &[
            "output-nodes-unknown-tether-size.toml:15:12: tether.cable.elements: expected an integer >= 1, found 0",
        ],
    },
    Case {
        file: "t-end-missing.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[solver]
atol = 1e-9
[output]
shape_times = [0.0, 100.0]
"#,
        errors: &[
            "t-end-missing.toml:8:1: solver.t_end: missing; expected a number > 0",
        ],
    },
    Case {
        file: "solver.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[solver]
t_end = 0.0
atol = 0.0
rtol = -1e-3
min_step = 1e-3
max_step = 1e-4
max_steps = 0
initial_step = -1.0
"#,
        errors: &[
            "solver.toml:9:9: solver.t_end: expected a number > 0, found 0.0",
            "solver.toml:10:8: solver.atol: expected a number > 0, found 0.0",
            "solver.toml:11:8: solver.rtol: expected a number >= 0, found -1e-3",
            "solver.toml:12:12: solver.min_step: expected min_step <= max_step, found min_step = 0.001 and max_step = 0.0001",
            "solver.toml:14:13: solver.max_steps: expected an integer >= 1, found 0",
            "solver.toml:15:16: solver.initial_step: expected a number > 0, found -1.0",
        ],
    },
    Case {
        file: "unknown-words.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
law = "elastic"
[initial]
state = "relaxed"
[solver]
method = "euler"
error_norm = "l2"
kinks = "ignore"
t_end = 1.0
"#,
        errors: &[
            "unknown-words.toml:19:7: tether.rope.law: unknown law \"elastic\"; expected one of: \"bilateral\", \"tension-only\"",
            "unknown-words.toml:21:9: initial.state: unknown state \"relaxed\"; expected one of: \"as-given\", \"static\", \"relative-equilibrium\"",
            "unknown-words.toml:23:10: solver.method: unknown method \"euler\"; expected one of: \"rkf45\", \"dopri5\", \"dop853\"",
            "unknown-words.toml:24:14: solver.error_norm: unknown error_norm \"l2\"; expected one of: \"max\", \"rms\"",
            "unknown-words.toml:25:9: solver.kinks: unknown kinks \"ignore\"; expected one of: \"locate\", \"step-across\"",
        ],
    },
    Case {
        file: "massless-node.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
position = [2.0, 0.0]
[[node]]
name = "bead"
mass = 0.0
position = [3.0, 0.0]
constraint = { line = [1.0, 0.0] }
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[solver]
t_end = 1.0
"#,
        errors: &[
            "massless-node.toml:7:1: node.ball.mass: node ball has no mass: give it a mass or a tether with mass",
            "massless-node.toml:12:8: node.bead.mass: node bead has no mass: give it a mass or a tether with mass",
        ],
    },
    Case {
        file: "massless-tether.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 4
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[solver]
t_end = 1.0
"#,
        errors: &[
            "massless-tether.toml:18:19: tether.rope.mass_per_length: tether rope has no mass, so its 3 interior nodes would have none: expected mass_per_length > 0, or elements = 1 for a massless tether",
        ],
    },
    Case {
        file: "dimensions.toml",
        text: r#"[model]
name = "m"
dimensions = 4
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "dimensions.toml:3:14: model.dimensions: expected 2 or 3, found 4",
        ],
    },
    Case {
        file: "non-finite.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ball"
mass = nan
position = [inf, 0.0]
[solver]
t_end = +inf
"#,
        errors: &[
            "non-finite.toml:6:8: node.ball.mass: expected a finite number, found nan",
            "non-finite.toml:7:13: node.ball.position[0]: expected a finite number, found inf",
            "non-finite.toml:9:9: solver.t_end: expected a finite number, found +inf",
        ],
    },
    Case {
        file: "central-gravity.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[gravity]
central = { mu = -3.986e14, center = [0.0, 0.0, 0.0], field = "linearised" }
[[node]]
name = "sat"
mass = 1.0
position = [7e6, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "central-gravity.toml:5:18: gravity.central.mu: expected a number > 0, found -3.986e14",
            "central-gravity.toml:5:29: gravity.central.center: unknown key; expected one of: mu, field",
            "central-gravity.toml:5:63: gravity.central.field: the linearised field (eq. 21) is taken about a rigid body, and the model has none: expected a [[body]], or field = \"exact\"",
        ],
    },
    Case {
        file: "central-and-uniform.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[gravity]
uniform = [0.0, 0.0, -9.8]
central = {}
[[node]]
name = "sat"
mass = 1.0
position = [7e6, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "central-and-uniform.toml:5:1: gravity.uniform: expected either uniform or central gravity, not both",
        ],
    },
    Case {
        file: "missing-sections.toml",
        text: r#"# nothing but a node
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
"#,
        errors: &[
            "missing-sections.toml:1:1: model: missing table [model]; expected name and dimensions",
            "missing-sections.toml:1:1: solver.t_end: missing table [solver]; expected at least t_end = <seconds>",
        ],
    },
    Case {
        file: "names.toml",
        text: r#"[model]
name = "9lives"
dimensions = 2
[[anchor]]
name = "Pin"
position = [0.0, 0.0]
[[node]]
name = "ball one"
mass = 1.0
position = [2.0, 0.0]
[[node]]
mass = 1.0
position = [3.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "names.toml:2:8: model.name: expected a name of lowercase letters, digits, '-' and '_' starting with a letter, found \"9lives\"",
            "names.toml:5:8: anchor[0].name: expected a name of lowercase letters, digits, '-' and '_' starting with a letter, found \"Pin\"",
            "names.toml:8:8: node[0].name: expected a name of lowercase letters, digits, '-' and '_' starting with a letter, found \"ball one\"",
            "names.toml:11:1: node[1].name: missing; expected a string",
        ],
    },
    Case {
        file: "not-an-array.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[anchor]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "not-an-array.toml:4:1: anchor: expected an array of tables [[anchor]], found a table",
        ],
    },
    Case {
        file: "zero-elements.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 0
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
"#,
        errors: &[
            "zero-elements.toml:15:12: tether.rope.elements: expected an integer >= 1, found 0",
        ],
    },
    Case {
        file: "too-many-elements.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 9223372036854775807
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
"#,
        errors: &[
            "too-many-elements.toml:15:12: tether.rope.elements: expected at most 1000000 elements, found 9223372036854775807",
        ],
    },
    Case {
        file: "gravity-empty.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[gravity]
[[node]]
name = "ball"
mass = 1.0
position = [2.0, 0.0]
velocity = 1979-05-27
[solver]
t_end = 1.0
"#,
        errors: &[
            "gravity-empty.toml:4:1: gravity.uniform: missing; expected an array of numbers (m/s²), e.g. uniform = [0.0, -9.8]",
            "gravity-empty.toml:9:12: node.ball.velocity: expected an array of 2 numbers, found a date-time",
        ],
    },
    Case {
        file: "body-dimensions.toml",
        text: r#"[model]
name = "m"
dimensions = 2
formulation = "rotating"
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
position = [0.0, 0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [1.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-dimensions.toml:3:14: model.dimensions: expected 3: a rigid body needs dimensions = 3",
            "body-dimensions.toml:4:15: model.formulation: unknown formulation \"rotating\"; expected one of: \"body-frame\", \"inertial\"",
        ],
    },
    Case {
        file: "body-restrictions.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "moon"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
position = [5.0, 0.0, 0.0]
[[anchor]]
name = "pin"
position = [0.0, 0.0, 1.0]
[[node]]
name = "bead"
mass = 1.0
position = [1.0, 0.0, 0.0]
constraint = { line = [1.0, 0.0, 0.0] }
[[node]]
name = "sat"
mass = 1.0
position = [2.0, 0.0, 0.0]
[initial]
state = "static"
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-restrictions.toml:9:1: body[1]: only one rigid body is supported",
            "body-restrictions.toml:14:1: anchor.pin: anchors are not supported with a rigid body yet",
            "body-restrictions.toml:21:14: node.bead.constraint: node constraints are not supported with a rigid body yet",
            "body-restrictions.toml:23:8: node.sat.name: duplicate name: \"sat\" is already the name of the body on line 5",
            "body-restrictions.toml:27:9: initial.state: state = \"static\" is not supported with a rigid body yet; expected \"as-given\" or \"relative-equilibrium\"",
        ],
    },
    Case {
        file: "relative-equilibrium-needs-orbit.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[gravity]
uniform = [0.0, 0.0, -9.81]
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
position = [0.0, 0.0, 0.0]
[initial]
state = "relative-equilibrium"
[solver]
t_end = 1.0
"#,
        errors: &[
            "relative-equilibrium-needs-orbit.toml:12:9: initial.state: state = \"relative-equilibrium\" needs [gravity] central (an orbit to rest in)",
        ],
    },
    Case {
        file: "relative-equilibrium-needs-body.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[gravity]
central = {}
[[node]]
name = "ball"
mass = 1.0
position = [7e6, 0.0, 0.0]
[initial]
state = "relative-equilibrium"
held = ["ball"]
[solver]
t_end = 1.0
"#,
        errors: &[
            "relative-equilibrium-needs-body.toml:12:1: initial.held: unused: held goes with state = \"static\"",
        ],
    },
    Case {
        file: "body-mass-properties.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "a"
mass = -1.0
inertia = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
centre_of_mass = [0.0, 0.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "b"
mass = 10.0
principal_moments = [1.0, 2.0, -3.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "c"
mass = 10.0
principal_moments = [1.0, 1.0, 3.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "d"
mass = 10.0
inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
centre_of_mass = [1.0, 0.0, 0.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "e"
mass = 10.0
inertia = [[1.0, 0.0], [0.0, 1.0]]
principal_moments = [1.0, 1.0, 1.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "f"
mass = 10.0
inertia = [[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]]
position = [0.0, 0.0, 0.0]
[[body]]
name = "g"
position = [0.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-mass-properties.toml:6:8: body.a.mass: expected a number > 0, found -1.0",
            "body-mass-properties.toml:7:11: body.a.inertia: expected a symmetric matrix, found inertia[0][1] = 0.5 and inertia[1][0] = 0",
            "body-mass-properties.toml:8:18: body.a.centre_of_mass: expected an array of 3 numbers (m, body axes), found 2 numbers",
            "body-mass-properties.toml:10:1: body[1]: only one rigid body is supported",
            "body-mass-properties.toml:13:21: body.b.principal_moments: the inertia about the centre of mass is not positive definite: its principal moments are -3, 1, 2 kg m²",
            "body-mass-properties.toml:15:1: body[2]: only one rigid body is supported",
            "body-mass-properties.toml:18:21: body.c.principal_moments: the principal moments about the centre of mass, 1, 1, 3 kg m², are not physically realisable: expected each to be at most the sum of the other two",
            "body-mass-properties.toml:20:1: body[3]: only one rigid body is supported",
            "body-mass-properties.toml:23:11: body.d.inertia: the inertia about the centre of mass (the given inertia minus m(|c|² E − c cᵀ)) is not positive definite: its principal moments are -9, -9, 1 kg m²",
            "body-mass-properties.toml:26:1: body[4]: only one rigid body is supported",
            "body-mass-properties.toml:30:1: body.e.principal_moments: expected either inertia (about the reference point) or principal_moments (about the centre of mass), not both",
            "body-mass-properties.toml:32:1: body[5]: only one rigid body is supported",
            "body-mass-properties.toml:35:29: body.f.inertia[1]: expected an array of 3 numbers (a row, kg m²), found 2 numbers",
            "body-mass-properties.toml:37:1: body[6]: only one rigid body is supported",
            "body-mass-properties.toml:37:1: body.g.mass: missing; expected a number > 0",
            "body-mass-properties.toml:37:1: body.g.inertia: missing; expected inertia = [[..], [..], [..]] (kg m², about the reference point, body axes) or principal_moments = [A, B, C] (kg m², about the centre of mass)",
        ],
    },
    Case {
        file: "body-attitude.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "a"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
attitude = "rodrigues"
quaternion = [1.0, 0.0, 0.0, 0.1]
position = [0.0, 0.0, 0.0]
angular_velocity = "spin"
[[body]]
name = "b"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
euler_angles_deg = [0.0, 0.0, 0.0]
quaternion = [1.0, 0.0, 0.0, 0.0]
attitude_relative_to = "local"
position = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 1.0]
[[body]]
name = "c"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
euler_angles_deg = [10.0, 20.0, 90.0]
position = [0.0, 0.0, 0.0]
[[body]]
name = "d"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
quaternion = [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]
position = [0.0, 0.0, 0.0]
[[body]]
name = "e"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
attitude = "quaternion"
quaternion = [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]
position = [0.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-attitude.toml:8:12: body.a.attitude: unknown attitude \"rodrigues\"; expected one of: \"euler-angles\", \"quaternion\"",
            "body-attitude.toml:9:14: body.a.quaternion: expected a unit quaternion (norm within 1e-6 of 1), found norm 1.004987562",
            "body-attitude.toml:11:20: body.a.angular_velocity: expected an array of 3 numbers (rad/s, body axes) or \"orbital\", found \"spin\"",
            "body-attitude.toml:12:1: body[1]: only one rigid body is supported",
            "body-attitude.toml:17:1: body.b.quaternion: expected either euler_angles_deg or quaternion, not both",
            "body-attitude.toml:18:24: body.b.attitude_relative_to: unknown attitude_relative_to \"local\"; expected one of: \"inertial\", \"orbital\"",
            "body-attitude.toml:20:20: body.b.angular_velocity: expected an array of 3 numbers (rad/s, body axes), found 2 numbers",
            "body-attitude.toml:21:1: body[2]: only one rigid body is supported",
            "body-attitude.toml:25:20: body.c.euler_angles_deg: the initial attitude is at gimbal lock of the Euler angles (|cos θ3| = 6.123233996e-17 < 1e-6), where ω = A(θ) θ̇ cannot be solved for the angle rates: expected attitude = \"quaternion\"",
            "body-attitude.toml:27:1: body[3]: only one rigid body is supported",
            "body-attitude.toml:31:14: body.d.quaternion: the initial attitude is at gimbal lock of the Euler angles (|cos θ3| = 6.123233996e-17 < 1e-6), where ω = A(θ) θ̇ cannot be solved for the angle rates: expected attitude = \"quaternion\"",
            "body-attitude.toml:33:1: body[4]: only one rigid body is supported",
        ],
    },
    Case {
        file: "body-motion.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[gravity]
uniform = [0.0, 0.0, -9.8]
[[body]]
name = "a"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
orbit = { altitude = 400e3 }
velocity = [1.0, 0.0, 0.0]
[[body]]
name = "b"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
[[body]]
name = "c"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
velocity = [1.0, 0.0, 0.0]
[[body]]
name = "d"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
orbit = { altitude = 400e3, radius = 7e6, eccentricity = 1.5, period = 5400 }
[[body]]
name = "e"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
orbit = { inclination_deg = 10 }
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-motion.toml:10:9: body.a.orbit: an orbit needs central gravity: expected [gravity] central = { ... }, or position and velocity instead of orbit",
            "body-motion.toml:11:1: body.a.velocity: expected either orbit or position and velocity, not both",
            "body-motion.toml:12:1: body[1]: only one rigid body is supported",
            "body-motion.toml:12:1: body.b.position: missing; expected position = [x, y, z] (m) with velocity (m/s), or orbit = { altitude = ... }",
            "body-motion.toml:16:1: body[2]: only one rigid body is supported",
            "body-motion.toml:16:1: body.c.position: missing; expected position = [x, y, z] (m) with velocity (m/s), or orbit = { altitude = ... }",
            "body-motion.toml:21:1: body[3]: only one rigid body is supported",
            "body-motion.toml:25:9: body.d.orbit: an orbit needs central gravity: expected [gravity] central = { ... }, or position and velocity instead of orbit",
            "body-motion.toml:25:29: body.d.orbit.radius: expected either altitude or radius, not both",
            "body-motion.toml:25:58: body.d.orbit.eccentricity: expected an eccentricity in [0, 1) (a closed orbit), found 1.5",
            "body-motion.toml:25:63: body.d.orbit.period: unknown key; expected one of: altitude, radius, inclination_deg, eccentricity",
            "body-motion.toml:26:1: body[4]: only one rigid body is supported",
            "body-motion.toml:30:9: body.e.orbit.altitude: missing; expected altitude (m above the Earth radius 6371100 m) or radius (m)",
            "body-motion.toml:30:9: body.e.orbit: an orbit needs central gravity: expected [gravity] central = { ... }, or position and velocity instead of orbit",
        ],
    },
    Case {
        file: "no-orbit-plane.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
attitude_relative_to = "orbital"
position = [7e6, 0.0, 0.0]
velocity = [-10.0, 0.0, 0.0]
angular_velocity = "orbital"
[[node]]
name = "ball"
mass = 1.0
relative_to = "sat"
axes = "orbital"
position = [1.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "no-orbit-plane.toml:8:24: body.sat.attitude_relative_to: the orbital axes are undefined: the body's position and velocity are parallel (R × V = 0)",
            "no-orbit-plane.toml:11:20: body.sat.angular_velocity: the orbital axes are undefined: the body's position and velocity are parallel (R × V = 0)",
        ],
    },
    Case {
        file: "body-references.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
attachments = { boom = [0.0, 0.0, -1.0], Arm = [1.0, 0.0, 0.0], tip = [1.0, 0.0], mast = "up" }
position = [0.0, 0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
relative_to = "ship"
axes = "body"
position = [0.0, 0.0, -3.0]
[[node]]
name = "bob"
mass = 1.0
relative_to = "sat"
position = [0.0, 0.0, -3.0]
[[node]]
name = "puck"
mass = 1.0
axes = "body"
position = [0.0, 0.0, -3.0]
[[node]]
name = "cone"
mass = 1.0
relative_to = "sat"
axes = "local"
position = [0.0, 0.0, -3.0]
[[tether]]
name = "one"
from = "sat"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[[tether]]
name = "two"
from = "sat.bom"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[[tether]]
name = "three"
from = "ship.boom"
to = "ball"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-references.toml:8:42: body.sat.attachments.Arm: expected an attachment name of lowercase letters, digits, '-' and '_' starting with a letter, found \"Arm\"",
            "body-references.toml:8:71: body.sat.attachments.tip: expected an array of 3 numbers (m, body axes, relative to the reference point), found 2 numbers",
            "body-references.toml:8:90: body.sat.attachments.mast: expected an array of 3 numbers (m, body axes, relative to the reference point), found \"up\"",
            "body-references.toml:13:15: node.ball.relative_to: no body is named \"ship\"; known bodies: sat",
            "body-references.toml:16:1: node.bob.axes: missing; expected one of: \"orbital\", \"body\", \"inertial\" (the axes position and velocity are given in)",
            "body-references.toml:24:1: node.puck.axes: unused: axes goes with relative_to = \"<body>\"",
            "body-references.toml:30:8: node.cone.axes: unknown axes \"local\"; expected one of: \"orbital\", \"body\", \"inertial\"",
            "body-references.toml:34:8: tether.one.from: \"sat\" is a body: expected one of its attachments, \"sat.<attachment>\"; known attachments: sat.boom, sat.tip, sat.mast",
            "body-references.toml:42:8: tether.two.from: body sat has no attachment \"bom\"; known attachments: sat.boom, sat.tip, sat.mast",
            "body-references.toml:50:8: tether.three.from: no anchor, node or body attachment is named \"ship.boom\"; known: ball, bob, puck, cone, sat.boom, sat.tip, sat.mast",
        ],
    },
    Case {
        file: "body-attachments-type.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "sat"
mass = 10.0
principal_moments = [1.0, 1.0, 1.0]
attachments = [0.0, 0.0, -1.0]
position = [0.0, 0.0, 0.0]
[[node]]
name = "ball"
mass = 1.0
position = [1.0, 0.0, 0.0]
[solver]
t_end = 1.0
"#,
        errors: &[
            "body-attachments-type.toml:8:15: body.sat.attachments: expected a table of named points, e.g. { boom = [0.0, 0.0, -1.0] }, found [0.0, 0.0, -1.0]",
        ],
    },
    Case {
        file: "empty.toml",
        text: "",
        errors: &[
            "empty.toml:1:1: model: missing table [model]; expected name and dimensions",
            "empty.toml:1:1: solver.t_end: missing table [solver]; expected at least t_end = <seconds>",
        ],
    },
    Case {
        file: "deployer-many.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
elements = 3
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
at = "to"
law = "mechanism"
element_length = 0.5
initial_length = 2.0
exit_softening = 0.8
programme = [{ rate = 1.0, until = 5.0 }, { rate = 2.0, until = 4.0 }, { table = [[5.0, 7.0], [6.0, 8.0]] }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-many.toml:11:1: tether.cable.deployer: the far end of a deploying tether (the end without the deployer) must be a free node, such as a load or an end mass: it is an anchor or a constrained node",
            "deployer-many.toml:15:1: tether.cable.elements: unused: a deploying tether's elements follow from deployer.element_length and the deployed length",
            "deployer-many.toml:19:1: tether.cable.deployer.inertia: missing; expected a number > 0",
            "deployer-many.toml:24:18: tether.cable.deployer.exit_softening: expected at most 2/3 of element_length = 0.5 m (the softened stiffness EA/p(l₁) must grow monotonically to EA/l), found 0.8",
            "deployer-many.toml:25:65: tether.cable.deployer.programme[1].until: expected a time after the piece's start, t = 5 s, found 4",
        ],
    },
    Case {
        file: "deployer-mechanism.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "mechanism"
inertia = 0.0
position_gain = -3.0
rate_gain = -1.0
brake_force = 2.0
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 20.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-mechanism.toml:20:11: tether.cable.deployer.inertia: expected a number > 0, found 0.0",
            "deployer-mechanism.toml:21:17: tether.cable.deployer.position_gain: expected a number >= 0, found -3.0",
            "deployer-mechanism.toml:22:13: tether.cable.deployer.rate_gain: expected a number >= 0, found -1.0",
            "deployer-mechanism.toml:23:1: tether.cable.deployer.brake_force: unused: only law = \"brake\" has a brake (a kinematic deployer pays out its programme, a mechanism has its own control force)",
            "deployer-mechanism.toml:26:13: tether.cable.deployer.programme: the programme asks for s = 12 m at t = 10 s, more tether than is stored: the tether's rest_length (deployed and stored) is 10 m, of which at most 9.75 m can be deployed (each node carries an element_length of tether centred on it, so the last half element stays in the store)",
        ],
    },
    Case {
        file: "deployer-mechanism-nominal.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "mechanism"
inertia = 1.0
nominal_force = 3.0
nominal_tension = { end_mass = -5.0, gravity = 9.81, orbit_rate = 1e-3, drag = 1.0 }
brake_only = "yes"
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 5.0
"#,
        errors: &[
            "deployer-mechanism-nominal.toml:21:1: tether.cable.deployer.nominal_force: unused beside nominal_tension: F_n is either a constant (nominal_force) or the programme's nominal tension (nominal_tension), not both",
            "deployer-mechanism-nominal.toml:22:32: tether.cable.deployer.nominal_tension.end_mass: expected a number > 0, found -5.0",
            "deployer-mechanism-nominal.toml:22:54: tether.cable.deployer.nominal_tension.orbit_rate: unused beside gravity: expected one field, `gravity` (m/s², uniform along the tether) or `orbit_rate` (rad/s, a circular orbit's gravity gradient), or neither (free space)",
            "deployer-mechanism-nominal.toml:22:73: tether.cable.deployer.nominal_tension.drag: unknown key; expected one of: end_mass, gravity, orbit_rate",
            "deployer-mechanism-nominal.toml:23:14: tether.cable.deployer.brake_only: expected true or false, found \"yes\"",
        ],
    },
    Case {
        file: "deployer-kinematic-gains.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
inertia = 3.0
rate_gain = 1.0
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-kinematic-gains.toml:20:1: tether.cable.deployer.inertia: unused: only law = \"mechanism\" has an inertia and a feedback force",
            "deployer-kinematic-gains.toml:21:1: tether.cable.deployer.rate_gain: unused: only law = \"mechanism\" has an inertia and a feedback force",
        ],
    },
    Case {
        file: "deployer-brake-pushes.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "brake"
brake_force = -2.0
brake_coefficient = 0.05
element_length = 0.5
initial_length = 2.0
exit_softening = 0.1
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-brake-pushes.toml:20:15: tether.cable.deployer.brake_force: a brake cannot push: expected T₀ >= 0 N (the exit tension is T₀ + k·u²), found -2",
            "deployer-brake-pushes.toml:21:21: tether.cable.deployer.brake_coefficient: a brake cannot push: expected at least the tether's mass_per_length μ = 0.1 kg/m (the brake's own force is T₀ + (k − μ)·u², negative at speed for k < μ), found 0.05",
            "deployer-brake-pushes.toml:24:1: tether.cable.deployer.exit_softening: unused: a brake is a force boundary on the newest node and has no exit element to soften",
            "deployer-brake-pushes.toml:25:13: tether.cable.deployer.programme: unused: a brake's payout follows from the motion (the exit tension is brake_force + brake_coefficient·u²); a programme is for law = \"kinematic\"",
        ],
    },
    Case {
        file: "deployer-brake-at-node.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[node]]
name = "ship"
mass = 500.0
position = [0.0, 0.0]
[[node]]
name = "tip"
mass = 5.0
position = [2.0, 0.0]
[[tether]]
name = "cable"
from = "ship"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "brake"
brake_force = 2.0
element_length = 0.5
initial_length = 2.0
exit_damping = 3.0
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-brake-at-node.toml:24:1: tether.cable.deployer.exit_damping: unused: a brake is a force boundary on the newest node and has no exit element to damp",
        ],
    },
    Case {
        file: "deployer-body.toml",
        text: r#"[model]
name = "m"
dimensions = 3
formulation = "body-frame"
[gravity]
central = {}
[[body]]
name = "sat"
mass = 100.0
principal_moments = [10.0, 12.0, 14.0]
attachments = { port = [1.0, 0.0, 0.0] }
attitude = "euler-angles"
position = [0.0, 0.0, 0.0]
velocity = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 0.0]
[[node]]
name = "tip"
mass = 5.0
relative_to = "sat"
axes = "body"
position = [3.0, 0.0, 0.0]
velocity = [0.1, 0.0, 0.0]
[[node]]
name = "far"
mass = 5.0
relative_to = "sat"
axes = "body"
position = [-3.0, 0.0, 0.0]
velocity = [0.0, 0.0, 0.0]
[[tether]]
name = "cable"
from = "sat.port"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e3
mass_per_length = 0.1
[tether.deployer]
law = "brake"
brake_force = 2.0
element_length = 0.5
initial_length = 2.0
[[tether]]
name = "other"
from = "tip"
to = "far"
rest_length = 10.0
axial_stiffness = 1e3
mass_per_length = 0.1
[tether.deployer]
at = "to"
law = "kinematic"
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 0.1, until = 10.0 }]
[initial]
state = "relative-equilibrium"
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-body.toml:37:1: tether.cable.deployer: a deploying tether starts from a given state: it has no relative equilibrium while it pays out (expected initial.state = \"as-given\")",
            "deployer-body.toml:49:1: tether.other.deployer: a second deploying tether: one per model for now (docs/deployment.md)",
            "deployer-body.toml:49:1: tether.other.deployer: a deploying tether starts from a given state: it has no relative equilibrium while it pays out (expected initial.state = \"as-given\")",
            "deployer-body.toml:50:6: tether.other.deployer.at: in a model with a body the deployer is the body: expected `at` to name the end of the tether at one of the body's attachments",
        ],
    },
    Case {
        file: "deployer-reel.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "drum"
position = [0.0, 0.0]
[[node]]
name = "tip"
mass = 5.0
position = [2.0, 0.0]
[[tether]]
name = "cable"
from = "drum"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
exit = "reel"
reel_radius = -0.5
reel_axis = [0.0, 0.0, 1.0]
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[[tether]]
name = "other"
from = "drum"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "mechanism"
inertia = 2.0
reel_inertia = 1.0
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 5.0
"#,
        errors: &[
            "deployer-reel.toml:18:1: tether.cable.deployer.reel_inertia: missing; expected a number >= 0",
            "deployer-reel.toml:20:8: tether.cable.deployer.exit: a rotating reel turns with the tether: expected law = \"mechanism\" with exit = \"reel\" (its inertia reel_inertia/reel_radius² and the tether on it follow the pull)",
            "deployer-reel.toml:21:15: tether.cable.deployer.reel_radius: expected a number > 0, found -0.5",
            "deployer-reel.toml:22:13: tether.cable.deployer.reel_axis: unused: only a reel at a body has an axis (at an anchor or a point mass there is no attitude for its spin to turn)",
            "deployer-reel.toml:33:1: tether.other.deployer: a second deploying tether: one per model for now (docs/deployment.md)",
            "deployer-reel.toml:36:1: tether.other.deployer.reel_inertia: unused: only exit = \"reel\" has a reel",
        ],
    },
    Case {
        file: "deployer-reel-body.toml",
        text: r#"[model]
name = "m"
dimensions = 3
[[body]]
name = "sat"
mass = 100.0
principal_moments = [10.0, 12.0, 14.0]
attachments = { port = [1.0, 0.0, 0.0] }
attitude = "quaternion"
position = [0.0, 0.0, 0.0]
velocity = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 0.0]
[[node]]
name = "tip"
mass = 5.0
relative_to = "sat"
axes = "body"
position = [3.0, 0.0, 0.0]
velocity = [0.1, 0.0, 0.0]
[[tether]]
name = "cable"
from = "sat.port"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e3
mass_per_length = 0.1
[tether.deployer]
law = "mechanism"
exit = "reel"
reel_inertia = 0.1
reel_radius = 0.2
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 0.1, until = 10.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-reel-body.toml:27:1: tether.cable.deployer.reel_axis: a rotating reel at a body spins about an axis fixed in the body, and its spin torques the body: expected reel_axis = [x, y, z] (body axes; payout turns the reel positively about it)",
        ],
    },
    Case {
        file: "deployer-brake-static.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[gravity]
uniform = [0.0, -9.81]
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "brake"
element_length = 0.5
initial_length = 2.0
[initial]
state = "static"
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-brake-static.toml:20:1: tether.cable.deployer.brake_force: missing; expected a number",
            "deployer-brake-static.toml:20:1: tether.cable.deployer.law: a brake starts from a given state: initial.state = \"static\" would need it to hold the tether at rest, which its law T₀ + k·u² does not describe (expected initial.state = \"as-given\")",
        ],
    },
    Case {
        file: "deployer-kinematic-brake-keys.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
brake_force = 3.0
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-kinematic-brake-keys.toml:20:1: tether.cable.deployer.brake_force: unused: only law = \"brake\" has a brake (a kinematic deployer pays out its programme, a mechanism has its own control force)",
        ],
    },
    Case {
        file: "deployer-greedy.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }, { exponential = 0.5, until = 8.0 }, { rate = -3.0, until = 20.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-greedy.toml:22:13: tether.cable.deployer.programme: the programme asks for s = 31.371823492366453 m at t = 8 s, more tether than is stored: the tether's rest_length (deployed and stored) is 10 m, of which at most 9.75 m can be deployed (each node carries an element_length of tether centred on it, so the last half element stays in the store)",
        ],
    },
    Case {
        file: "deployer-at-node.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
constraint = { line = [0.0, 1.0] }
[[node]]
name = "tip"
mass = 1.0
position = [0.0, -4.0]
[[tether]]
name = "cable"
from = "load"
to = "tip"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
element_length = 0.5
initial_length = 2.0
programme = [{ rate = -1.0, until = 3.0 }, { rate = 1.0, exponential = 0.1, until = 4.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-at-node.toml:23:1: tether.cable.deployer.at: a deployer must be at an anchor or at a free node (a spacecraft as a point mass), and this end of the tether is a constrained node: expected `at` to name an anchor's or a free node's end (\"from\" or \"to\")",
            "deployer-at-node.toml:27:44: tether.cable.deployer.programme[1]: expected exactly one of `rate` (m/s), `exponential` (1/s: ṡ = c·s) or `table` ([[t, s], …]), found rate and exponential",
        ],
    },
    Case {
        file: "deployer-far-anchor.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[anchor]]
name = "load"
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
element_length = 0.5
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-far-anchor.toml:10:1: tether.cable.deployer: the far end of a deploying tether (the end without the deployer) must be a free node, such as a load or an end mass: it is an anchor or a constrained node",
        ],
    },
    Case {
        file: "deployer-tiny-elements.toml",
        text: r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "load"
mass = 5.0
position = [0.0, -2.0]
[[tether]]
name = "cable"
from = "pin"
to = "load"
rest_length = 10.0
axial_stiffness = 1e5
mass_per_length = 0.1
[tether.deployer]
law = "kinematic"
element_length = 1e-30
initial_length = 2.0
programme = [{ rate = 1.0, until = 5.0 }]
[solver]
t_end = 10.0
"#,
        errors: &[
            "deployer-tiny-elements.toml:18:1: tether.cable.deployer.element_length: expected at most 1e6 nodes on the whole tether: an element_length of at least rest_length / 1e6 = 1e-5 m, found 1e-30",
        ],
    },
];

#[test]
fn every_bad_spec_reports_exactly_its_errors() {
    let mut failures = Vec::new();
    for case in CASES {
        let got: Vec<String> = match parse(case.text, case.file) {
            Ok(_) => vec!["(parsed without errors)".to_string()],
            Err(e) => e.lines(),
        };
        let want: Vec<String> = case.errors.iter().map(|s| s.to_string()).collect();
        if got != want {
            failures.push(format!(
                "{}:\n  want:\n    {}\n  got:\n    {}",
                case.file,
                want.join("\n    "),
                got.join("\n    ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases differ:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

#[test]
fn spans_agree_with_line_and_column() {
    for case in CASES {
        let Err(errors) = parse(case.text, case.file) else {
            panic!("{} parsed", case.file)
        };
        assert_eq!(errors.file, case.file);
        for e in &errors.errors {
            let end = e.offset + e.len;
            assert!(end <= case.text.len(), "{e}");
            assert!(
                case.text.is_char_boundary(e.offset) && case.text.is_char_boundary(end),
                "{e}"
            );
            // Line and column counted independently from the offset.
            let before = &case.text[..e.offset];
            let line = 1 + before.bytes().filter(|b| *b == b'\n').count();
            let column = 1 + before.chars().rev().take_while(|c| *c != '\n').count();
            assert_eq!((e.line, e.column), (line, column), "{e}");
            assert_eq!(e.file, case.file);
        }
    }
}

#[test]
fn unknown_key_span_is_the_key_itself() {
    let case = CASES
        .iter()
        .find(|c| c.file == "unknown-keys.toml")
        .unwrap();
    let errors = parse(case.text, case.file).unwrap_err();
    let spans: Vec<&str> = errors
        .errors
        .iter()
        .map(|e| &case.text[e.offset..e.offset + e.len])
        .collect();
    assert_eq!(spans, ["colour", "speed", "length", "plot"]);
}

#[test]
fn miette_report_shows_every_error_in_context() {
    let case = CASES
        .iter()
        .find(|c| c.file == "tether-numbers.toml")
        .unwrap();
    let errors = parse(case.text, case.file).unwrap_err();
    let mut out = String::new();
    miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
        .render_report(&mut out, &errors)
        .unwrap();
    assert!(out.contains("tether-numbers.toml"), "{out}");
    for e in &errors.errors {
        assert!(
            out.contains(&e.message),
            "missing {:?} in\n{out}",
            e.message
        );
    }
    assert!(out.contains("young_modulus = -1.6e9"), "{out}");
    // Display: one line per error.
    assert_eq!(errors.to_string().lines().count(), errors.errors.len());
}

#[test]
fn load_names_the_file_as_given() {
    let err = tros_spec::load(std::path::Path::new("no/such/spec.toml")).unwrap_err();
    assert_eq!(err.errors.len(), 1);
    assert!(err.errors[0]
        .to_string()
        .starts_with("no/such/spec.toml:1:1: file: cannot read the spec"));
}
