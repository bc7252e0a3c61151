//! A policy as an ONNX model (`actor export --onnx`), for robot stacks and other languages.
//!
//! The graph is the policy network of [`crate::nets`], operator for operator: the observation's
//! branches cut out with `Slice`, each layer a `Gemm` (y = x·Wᵀ + b), `LayerNormalization`
//! (ε 1e-5, libtorch's), `Relu`, the branches `Add`ed, the κ branch `Sub`tracted, and for TD3
//! and DDPG `Tanh` scaled to the action bounds. Its one input is `observation`, `N × width`
//! (float32, N chosen at run time), in the order of the observation mode's fields; its
//! outputs:
//!
//! - TD3, DDPG: `action`, `N × 2` (Δy, Δz in m) or `N × 3` (visual modes: Δy, Δz, Δω in rad/s);
//! - Double-DQN: `q`, `N × 9|27` (one value per discrete action), `index`, `N` (int64: the
//!   arg-max, the first of equal values, as the Rust policy takes it), and `action`, the
//!   physical action of that index from the thesis's table (Appendix A.1), `N × 2|3`.
//!
//! The model's metadata (`metadata_props`) names the algorithm, the observation mode and its
//! components, the action components, the bounds and the policy version. Written with `prost`
//! from the schema's messages ([`proto`]); opset 17, IR version 8.
pub mod proto;

use prost::Message;
use tch::Tensor;

use crate::{AgentError, Policy};
use proto::{
    AttributeProto, Dimension, GraphProto, ModelProto, NodeProto, OperatorSetIdProto,
    StringStringEntryProto, TensorProto, TensorShapeProto, TensorTypeProto, TypeProto,
    ValueInfoProto,
};

/// The operator set the graph uses (LayerNormalization needs 17).
pub const OPSET: i64 = 17;
/// The IR version of opset 17.
pub const IR_VERSION: i64 = 8;
/// libtorch's LayerNorm ε (`nn::LayerNormConfig`'s default, which the networks use).
const LAYER_NORM_EPS: f32 = 1e-5;

/// The graph under construction: nodes in order, constants, a counter for value names.
struct Builder<'a> {
    weights: std::collections::HashMap<String, Tensor>,
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
    next: usize,
    policy: &'a Policy,
}

fn int_attr(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        i,
        r#type: 2,
        ..Default::default()
    }
}

fn float_attr(name: &str, f: f32) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        f,
        r#type: 1,
        ..Default::default()
    }
}

fn float_info(name: &str, dims: &[Dimension], doc: &str) -> ValueInfoProto {
    typed_info(name, proto::FLOAT, dims, doc)
}

fn typed_info(name: &str, elem_type: i32, dims: &[Dimension], doc: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type,
                shape: Some(TensorShapeProto { dim: dims.to_vec() }),
            }),
        }),
        doc_string: doc.into(),
    }
}

fn batch() -> Dimension {
    Dimension {
        dim_value: None,
        dim_param: Some("N".into()),
    }
}

fn fixed(n: usize) -> Dimension {
    Dimension {
        dim_value: Some(n as i64),
        dim_param: None,
    }
}

impl Builder<'_> {
    /// Adds `op` on `inputs`; returns its output's name.
    fn node(&mut self, op: &str, inputs: &[&str], attribute: Vec<AttributeProto>) -> String {
        self.next += 1;
        let out = format!("{}_{}", op.to_lowercase(), self.next);
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![out.clone()],
            name: format!("{op}_{}", self.next),
            op_type: op.into(),
            attribute,
        });
        out
    }

    /// Renames the last node's output (a graph output's name).
    fn name_last(&mut self, name: &str) {
        if let Some(n) = self.nodes.last_mut() {
            n.output = vec![name.into()];
        }
    }

    fn constant_f32(&mut self, name: &str, dims: Vec<i64>, data: Vec<f32>) -> String {
        self.initializers.push(TensorProto {
            dims,
            data_type: proto::FLOAT,
            float_data: data,
            name: name.into(),
            ..Default::default()
        });
        name.into()
    }

    fn constant_i64(&mut self, name: &str, data: Vec<i64>) -> String {
        self.initializers.push(TensorProto {
            dims: vec![data.len() as i64],
            data_type: proto::INT64,
            int64_data: data,
            name: name.into(),
            ..Default::default()
        });
        name.into()
    }

    /// The policy's variable `name` as a constant of the graph.
    fn weight(&mut self, name: &str) -> Result<String, AgentError> {
        let t = self.weights.get(name).ok_or_else(|| AgentError::Export {
            message: format!("the policy has no variable {name}"),
        })?;
        let dims = t.size();
        let data = Vec::<f32>::try_from(t.flatten(0, -1)).map_err(|e| AgentError::Export {
            message: format!("{name}: {e}"),
        })?;
        Ok(self.constant_f32(name, dims, data))
    }

    /// Columns `from..from + len` of `x` (axis 1).
    fn columns(&mut self, x: &str, from: usize, len: usize) -> String {
        let tag = format!("cols_{from}_{len}");
        let starts = self.constant_i64(&format!("{tag}.starts"), vec![from as i64]);
        let ends = self.constant_i64(&format!("{tag}.ends"), vec![(from + len) as i64]);
        let axes = self.constant_i64(&format!("{tag}.axes"), vec![1]);
        self.node("Slice", &[x, &starts, &ends, &axes], vec![])
    }

    /// `x·Wᵀ + b` of the linear layer `prefix` (`prefix.weight`, `prefix.bias`).
    fn linear(&mut self, x: &str, prefix: &str) -> Result<String, AgentError> {
        let w = self.weight(&format!("{prefix}.weight"))?;
        let b = self.weight(&format!("{prefix}.bias"))?;
        Ok(self.node("Gemm", &[x, &w, &b], vec![int_attr("transB", 1)]))
    }

    fn layer_norm(&mut self, x: &str, prefix: &str) -> Result<String, AgentError> {
        if !self.policy.config().net.layer_norm {
            return Ok(x.to_owned());
        }
        let s = self.weight(&format!("{prefix}.weight"))?;
        let b = self.weight(&format!("{prefix}.bias"))?;
        Ok(self.node(
            "LayerNormalization",
            &[x, &s, &b],
            vec![int_attr("axis", -1), float_attr("epsilon", LAYER_NORM_EPS)],
        ))
    }

    /// A branch's two layers (`Dense::pre`): fc1, LN, ReLU, fc2, LN.
    fn dense(&mut self, x: &str, branch: &str) -> Result<String, AgentError> {
        let h = self.linear(x, &format!("{branch}.fc1"))?;
        let h = self.layer_norm(&h, &format!("{branch}.ln1"))?;
        let h = self.node("Relu", &[&h], vec![]);
        let h = self.linear(&h, &format!("{branch}.fc2"))?;
        self.layer_norm(&h, &format!("{branch}.ln2"))
    }

    /// The network's output before tanh (actor) or the Q values (Double-DQN).
    fn pre(&mut self, obs: &str) -> Result<String, AgentError> {
        let layout = self.policy.config().obs.layout();
        let state = self.columns(obs, 0, layout.state);
        let mut h = self.dense(&state, "state")?;
        for (branch, offset, len) in [
            ("cam1", layout.cam1_offset(), layout.cam1),
            ("cam2", layout.cam2_offset(), layout.cam2),
        ] {
            if len > 0 {
                let x = self.columns(obs, offset, len);
                let b = self.dense(&x, branch)?;
                h = self.node("Add", &[&h, &b], vec![]);
            }
        }
        let h = self.node("Relu", &[&h], vec![]);
        let mut pre = self.linear(&h, "head")?;
        if layout.kappa {
            let k = self.columns(obs, layout.kappa_offset(), 1);
            let k = self.linear(&k, "kappa1")?;
            let k = self.node("Relu", &[&k], vec![]);
            let k = self.linear(&k, "kappa2")?;
            pre = self.node("Sub", &[&pre, &k], vec![]);
        }
        Ok(pre)
    }
}

/// The ONNX model of `policy` (file bytes). `discrete_actions` is Double-DQN's action table
/// (index → physical action), required for it and ignored otherwise.
pub fn export(
    policy: &Policy,
    discrete_actions: Option<&[Vec<f32>]>,
) -> Result<Vec<u8>, AgentError> {
    let config = policy.config();
    let (algo, obs) = (config.algo, config.obs);
    let layout = obs.layout();
    let mut b = Builder {
        weights: policy.variables(),
        nodes: Vec::new(),
        initializers: Vec::new(),
        next: 0,
        policy,
    };
    let pre = b.pre("observation")?;
    let action_dim = obs.action_dim();
    let mut outputs = Vec::new();
    if algo.discrete() {
        let table = discrete_actions.ok_or_else(|| AgentError::Export {
            message: "Double-DQN's model needs its discrete action table".into(),
        })?;
        let n = config.n_actions();
        if table.len() != n || table.iter().any(|a| a.len() != action_dim) {
            return Err(AgentError::Export {
                message: format!(
                    "the action table has {} rows, the Q network {n} outputs of actions of {action_dim}",
                    table.len()
                ),
            });
        }
        b.name_last("q");
        b.node(
            "ArgMax",
            &["q"],
            vec![int_attr("axis", 1), int_attr("keepdims", 0)],
        );
        b.name_last("index");
        let flat: Vec<f32> = table.iter().flatten().copied().collect();
        let t = b.constant_f32("action_table", vec![n as i64, action_dim as i64], flat);
        b.node("Gather", &[&t, "index"], vec![int_attr("axis", 0)]);
        b.name_last("action");
        outputs.push(float_info(
            "q",
            &[batch(), fixed(n)],
            "Q value of each discrete action",
        ));
        outputs.push(typed_info(
            "index",
            proto::INT64,
            &[batch()],
            "the greedy action's index (first of equal values)",
        ));
    } else {
        let t = b.node("Tanh", &[&pre], vec![]);
        let bounds = b.constant_f32("bounds", vec![action_dim as i64], config.bounds());
        b.node("Mul", &[&t, &bounds], vec![]);
        b.name_last("action");
    }
    outputs.push(float_info(
        "action",
        &[batch(), fixed(action_dim)],
        "Δy, Δz (m) [, Δω (rad/s)] per step",
    ));
    let names = obs.observation_names();
    let action_names = ["dy (m)", "dz (m)", "domega (rad/s)"][..action_dim].join(",");
    let meta = [
        ("pour.algo", algo.name().to_owned()),
        ("pour.obs", obs.name().to_owned()),
        ("pour.observation", names.join(",")),
        ("pour.action", action_names),
        (
            "pour.bounds",
            config
                .bounds()
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(","),
        ),
        ("pour.policy_version", policy.version().to_string()),
    ];
    let model = ModelProto {
        ir_version: IR_VERSION,
        producer_name: "pour".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        domain: "pour".into(),
        model_version: policy.version() as i64,
        doc_string: format!(
            "pour {} policy on {} observations (input `observation`, N × {}); see pour's README",
            algo,
            obs,
            layout.dim()
        ),
        graph: Some(GraphProto {
            node: b.nodes,
            name: format!("pour-{algo}-{obs}"),
            initializer: b.initializers,
            doc_string: String::new(),
            input: vec![float_info(
                "observation",
                &[batch(), fixed(layout.dim())],
                &names.join(", "),
            )],
            output: outputs,
        }),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        metadata_props: meta
            .into_iter()
            .map(|(k, v)| StringStringEntryProto {
                key: k.into(),
                value: v,
            })
            .collect(),
    };
    Ok(model.encode_to_vec())
}
