//! An ONNX graph builder, enough for the policy networks: constants, nodes, one input and one
//! output, serialized as an ONNX `ModelProto` (protobuf, written here field by field: the few
//! messages ONNX needs are small, and a protobuf code generator would be the larger dependency).
//!
//! Opset 13. Every module that can be exported adds its own nodes (`Mlp::to_onnx`,
//! `Moe::to_onnx`), so the graph computes what the module's `forward` computes.

use burn::nn::Linear;
use burn::prelude::*;

use super::activation::Activation;

/// The ONNX operator set the graph is written for.
pub const OPSET: i64 = 13;
/// ONNX IR version 7 goes with opset 13.
const IR_VERSION: i64 = 7;
/// TensorProto.DataType.
const FLOAT: i64 = 1;
const INT64: i64 = 7;

/// Protobuf wire format: varints, and length-delimited fields.
mod wire {
    pub fn varint(out: &mut Vec<u8>, mut v: u64) {
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }

    fn key(out: &mut Vec<u8>, field: u32, wire_type: u8) {
        varint(out, ((field as u64) << 3) | wire_type as u64);
    }

    pub fn int(out: &mut Vec<u8>, field: u32, v: i64) {
        key(out, field, 0);
        varint(out, v as u64);
    }

    pub fn float(out: &mut Vec<u8>, field: u32, v: f32) {
        key(out, field, 5);
        out.extend_from_slice(&v.to_le_bytes());
    }

    pub fn bytes(out: &mut Vec<u8>, field: u32, v: &[u8]) {
        key(out, field, 2);
        varint(out, v.len() as u64);
        out.extend_from_slice(v);
    }

    pub fn string(out: &mut Vec<u8>, field: u32, v: &str) {
        bytes(out, field, v.as_bytes());
    }
}

/// A node attribute.
pub enum Attribute {
    Int(&'static str, i64),
    Float(&'static str, f32),
    Ints(&'static str, Vec<i64>),
}

impl Attribute {
    /// AttributeProto: name 1, f 2, i 3, ints 8, type 20 (FLOAT 1, INT 2, INTS 7).
    fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        match self {
            Attribute::Int(name, v) => {
                wire::string(&mut out, 1, name);
                wire::int(&mut out, 3, *v);
                wire::int(&mut out, 20, 2);
            }
            Attribute::Float(name, v) => {
                wire::string(&mut out, 1, name);
                wire::float(&mut out, 2, *v);
                wire::int(&mut out, 20, 1);
            }
            Attribute::Ints(name, values) => {
                wire::string(&mut out, 1, name);
                for v in values {
                    wire::int(&mut out, 8, *v);
                }
                wire::int(&mut out, 20, 7);
            }
        }
        out
    }
}

/// A graph under construction. Value names are generated; every method returns the name of the
/// value it produced.
#[derive(Default)]
pub struct OnnxGraph {
    nodes: Vec<Vec<u8>>,
    initializers: Vec<Vec<u8>>,
    names: usize,
}

/// TensorProto: dims 1, data_type 2, name 8, raw_data 9 (little-endian values).
fn tensor_proto(name: &str, dims: &[usize], data_type: i64, raw: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for &d in dims {
        wire::int(&mut out, 1, d as i64);
    }
    wire::int(&mut out, 2, data_type);
    wire::string(&mut out, 8, name);
    wire::bytes(&mut out, 9, raw);
    out
}

/// ValueInfoProto of a float tensor: name 1, type 2 → TypeProto.tensor_type 1 → elem_type 1,
/// shape 2 → dim 1 → dim_value 1 or dim_param 2 (`None`: the batch, named "batch").
fn float_value_info(name: &str, dims: &[Option<usize>]) -> Vec<u8> {
    let mut shape = Vec::new();
    for d in dims {
        let mut dim = Vec::new();
        match d {
            Some(v) => wire::int(&mut dim, 1, *v as i64),
            None => wire::string(&mut dim, 2, "batch"),
        }
        wire::bytes(&mut shape, 1, &dim);
    }
    let mut tensor = Vec::new();
    wire::int(&mut tensor, 1, FLOAT);
    wire::bytes(&mut tensor, 2, &shape);
    let mut type_proto = Vec::new();
    wire::bytes(&mut type_proto, 1, &tensor);
    let mut out = Vec::new();
    wire::string(&mut out, 1, name);
    wire::bytes(&mut out, 2, &type_proto);
    out
}

impl OnnxGraph {
    fn fresh(&mut self, hint: &str) -> String {
        self.names += 1;
        format!("{hint}_{}", self.names)
    }

    /// A float constant of shape `dims`.
    pub fn constant(&mut self, hint: &str, dims: &[usize], values: &[f32]) -> String {
        assert_eq!(
            dims.iter().product::<usize>(),
            values.len(),
            "constant {hint}: shape and values"
        );
        let name = self.fresh(hint);
        let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializers.push(tensor_proto(&name, dims, FLOAT, &raw));
        name
    }

    /// The values of a burn tensor as a constant of the same shape.
    pub fn tensor<const D: usize>(&mut self, hint: &str, t: Tensor<D>) -> String {
        let dims = t.dims();
        let values = t
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .expect("f32 values");
        self.constant(hint, &dims, &values)
    }

    /// A 1-D int64 constant (shapes, axes, slice bounds).
    pub fn ints(&mut self, hint: &str, values: &[i64]) -> String {
        let name = self.fresh(hint);
        let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializers
            .push(tensor_proto(&name, &[values.len()], INT64, &raw));
        name
    }

    /// One node `op(inputs)` with `attributes`; its single output.
    pub fn node(&mut self, op: &str, inputs: &[&str], attributes: &[Attribute]) -> String {
        let output = self.fresh(&op.to_lowercase());
        self.node_into(op, inputs, attributes, &output);
        output
    }

    /// NodeProto: input 1, output 2, name 3, op_type 4, attribute 5.
    fn node_into(&mut self, op: &str, inputs: &[&str], attributes: &[Attribute], output: &str) {
        let mut out = Vec::new();
        for i in inputs {
            wire::string(&mut out, 1, i);
        }
        wire::string(&mut out, 2, output);
        wire::string(&mut out, 3, &format!("{op}:{output}"));
        wire::string(&mut out, 4, op);
        for a in attributes {
            wire::bytes(&mut out, 5, &a.encode());
        }
        self.nodes.push(out);
    }

    /// x W + b of a burn `Linear` (W is [in, out], as burn stores it).
    pub fn linear(&mut self, layer: &Linear, x: &str) -> String {
        let w = self.tensor("weight", layer.weight.val());
        let product = self.node("MatMul", &[x, &w], &[]);
        match &layer.bias {
            Some(b) => {
                let b = self.tensor("bias", b.val());
                self.node("Add", &[&product, &b], &[])
            }
            None => product,
        }
    }

    /// σ(x).
    pub fn activation(&mut self, activation: Activation, x: &str) -> String {
        match activation {
            Activation::Elu => self.node("Elu", &[x], &[Attribute::Float("alpha", 1.0)]),
            Activation::Relu => self.node("Relu", &[x], &[]),
            Activation::Tanh => self.node("Tanh", &[x], &[]),
        }
    }

    /// Σ over `axes`, the reduced axes kept with size 1.
    pub fn reduce_sum(&mut self, x: &str, axes: &[i64]) -> String {
        let axes = self.ints("axes", axes);
        self.node("ReduceSum", &[x, &axes], &[Attribute::Int("keepdims", 1)])
    }

    /// x[.., start..end, ..] along `axis`.
    pub fn slice(&mut self, x: &str, axis: i64, start: i64, end: i64) -> String {
        let (starts, ends, axes) = (
            self.ints("starts", &[start]),
            self.ints("ends", &[end]),
            self.ints("axes", &[axis]),
        );
        self.node("Slice", &[x, &starts, &ends, &axes], &[])
    }

    /// x reshaped to `shape` (0 keeps that dimension, −1 infers it).
    pub fn reshape(&mut self, x: &str, shape: &[i64]) -> String {
        let shape = self.ints("shape", shape);
        self.node("Reshape", &[x, &shape], &[])
    }

    /// The model: the graph from `input` (float, `input_dims`, `None` for the batch) to the
    /// value `output`, renamed `output_name`. ModelProto: ir_version 1, producer_name 2,
    /// graph 7, opset_import 8; GraphProto: node 1, name 2, initializer 5, doc_string 10,
    /// input 11, output 12.
    pub fn finish(
        mut self,
        input: (&str, &[Option<usize>]),
        output: (&str, &str, &[Option<usize>]),
        doc: &str,
    ) -> Vec<u8> {
        let (value, output_name, output_dims) = output;
        self.node_into("Identity", &[value], &[], output_name);
        let mut graph = Vec::new();
        for n in &self.nodes {
            wire::bytes(&mut graph, 1, n);
        }
        wire::string(&mut graph, 2, "modskill_policy");
        for t in &self.initializers {
            wire::bytes(&mut graph, 5, t);
        }
        wire::string(&mut graph, 10, doc);
        wire::bytes(&mut graph, 11, &float_value_info(input.0, input.1));
        wire::bytes(&mut graph, 12, &float_value_info(output_name, output_dims));
        let mut opset = Vec::new();
        wire::string(&mut opset, 1, "");
        wire::int(&mut opset, 2, OPSET);
        let mut model = Vec::new();
        wire::int(&mut model, 1, IR_VERSION);
        wire::string(&mut model, 2, "modskill");
        wire::string(&mut model, 3, env!("CARGO_PKG_VERSION"));
        wire::bytes(&mut model, 7, &graph);
        wire::bytes(&mut model, 8, &opset);
        model
    }
}

#[cfg(test)]
mod tests {
    use super::wire;

    #[test]
    fn varints_are_little_endian_base_128() {
        let encode = |v| {
            let mut out = Vec::new();
            wire::varint(&mut out, v);
            out
        };
        assert_eq!(encode(1), [0x01]);
        assert_eq!(encode(300), [0xac, 0x02]);
        assert_eq!(encode(u64::MAX).len(), 10);
        // A negative int64 travels as its two's complement, ten bytes.
        let mut out = Vec::new();
        wire::int(&mut out, 1, -1);
        assert_eq!(out.len(), 11);
    }
}
