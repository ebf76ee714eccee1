//! Read-only parameter services (`--parameter-services`): `rcl_interfaces`'
//! `list_parameters`, `get_parameters`, `get_parameter_types` and `describe_parameters` of a
//! node, answering with the values of its flags ([`crate::ros_args::parameters`]), so that
//! `ros2 param list/get` and rclpy clients read a running node's settings. Setting is refused
//! (`successful: false`, read-only): the nodes take their configuration once, at start-up.
//!
//! ros2-client serves parameters from its spinner, which our nodes do not run (it would read
//! `/clock` with the wrong type, see [`crate::matching`]), so the node serves them itself.
//! They are off by default: twelve DDS endpoints per node that every participant of the
//! domain discovers (docs/performance.md has what they cost at start-up).

use futures::StreamExt;
use ros2_client::dds::{Server, ServiceMapping};
use ros2_client::parameters::raw;
use ros2_client::qos::History;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{Name, Node, QosProfile, ServiceTypeName};

use crate::ros_args::Param;
use crate::{ros_err, RosError};

/// The names `request` lists: all, or those under one of its prefixes (`prefix` itself or
/// `prefix.`...), at most `depth` levels below it (0: any depth).
pub fn list(
    params: &[(String, Param)],
    request: &rcl::ListParametersRequest,
) -> rcl::ListParametersResult {
    let depth_ok =
        |rest: &str| request.depth == 0 || (rest.matches('.').count() as u64) < request.depth;
    let names = params
        .iter()
        .map(|(name, _)| name)
        .filter(|name| {
            if request.prefixes.is_empty() {
                return depth_ok(name);
            }
            request.prefixes.iter().any(|p| {
                *name == p
                    || name
                        .strip_prefix(p.as_str())
                        .and_then(|rest| rest.strip_prefix('.'))
                        .is_some_and(depth_ok)
            })
        })
        .cloned()
        .collect();
    rcl::ListParametersResult {
        names,
        prefixes: Vec::new(),
    }
}

/// The value of each of `names` (NOT_SET for an unknown one, as rclcpp answers).
pub fn get(params: &[(String, Param)], names: &[String]) -> Vec<raw::ParameterValue> {
    names.iter().map(|n| value(find(params, n))).collect()
}

/// The type of each of `names` (`raw::ParameterType`; NOT_SET for an unknown one).
pub fn types(params: &[(String, Param)], names: &[String]) -> Vec<u8> {
    get(params, names).iter().map(|v| v.ptype).collect()
}

/// The descriptor of each of `names`: read-only, with its type.
pub fn describe(params: &[(String, Param)], names: &[String]) -> Vec<raw::ParameterDescriptor> {
    names
        .iter()
        .map(|n| raw::ParameterDescriptor {
            name: n.clone(),
            r#type: value(find(params, n)).ptype,
            description: format!("the --{} flag", n.replace('_', "-")),
            additional_constraints: String::new(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: Vec::new(),
            integer_range: Vec::new(),
        })
        .collect()
}

/// The answer to a request to set parameters.
pub fn refusal() -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: false,
        reason:
            "read-only: the node takes its parameters at start-up (--ros-args -p, --params-file)"
                .to_string(),
    }
}

fn find<'a>(params: &'a [(String, Param)], name: &str) -> Option<&'a Param> {
    params.iter().rev().find(|(n, _)| n == name).map(|(_, p)| p)
}

fn value(p: Option<&Param>) -> raw::ParameterValue {
    use ros2_client::parameters::ParameterValue as V;
    let v = match p {
        None => V::NotSet,
        Some(Param::Bool(b)) => V::Boolean(*b),
        Some(Param::Integer(i)) => V::Integer(*i),
        Some(Param::Double(x)) => V::Double(*x),
        Some(Param::String(s)) => V::String(s.clone()),
        Some(Param::StringArray(v)) => V::StringArray(v.clone()),
    };
    raw::ParameterValue::from(v)
}

/// The service `leaf` of type `rcl_interfaces/srv/TYPE_NAME` of the node `fqn`.
fn server<Req, Resp>(
    node: &mut Node,
    fqn: &str,
    leaf: &str,
    type_name: &str,
) -> Result<Server<Req, Resp>, RosError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let name = Name::new(fqn, leaf).map_err(|e| ros_err("service name", e))?;
    let type_name = ServiceTypeName::new("rcl_interfaces", type_name);
    // rmw's services default: reliable, volatile, keep-last 10.
    let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    node.create_server(
        ServiceMapping::Enhanced,
        &name,
        &type_name,
        qos.clone(),
        qos,
    )
    .map_err(|e| ros_err(leaf, e))
}

/// The services of `node`, served on the current tokio `LocalSet` until the node ends.
pub fn serve(node: &mut Node) -> Result<tokio::task::JoinHandle<()>, RosError> {
    let fqn = node.fully_qualified_name();
    let list_srv: Server<rcl::ListParametersRequest, rcl::ListParametersResponse> =
        server(node, &fqn, "list_parameters", "ListParameters")?;
    let get_srv: Server<rcl::GetParametersRequest, rcl::GetParametersResponse> =
        server(node, &fqn, "get_parameters", "GetParameters")?;
    let types_srv: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse> =
        server(node, &fqn, "get_parameter_types", "GetParameterTypes")?;
    let describe_srv: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse> =
        server(node, &fqn, "describe_parameters", "DescribeParameters")?;
    let set_srv: Server<rcl::SetParametersRequest, rcl::SetParametersResponse> =
        server(node, &fqn, "set_parameters", "SetParameters")?;
    let atomic_srv: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse> =
        server(
            node,
            &fqn,
            "set_parameters_atomically",
            "SetParametersAtomically",
        )?;
    Ok(tokio::task::spawn_local(async move {
        let params = crate::ros_args::parameters();
        let mut lists = list_srv.receive_request_stream();
        let mut gets = get_srv.receive_request_stream();
        let mut typeqs = types_srv.receive_request_stream();
        let mut describes = describe_srv.receive_request_stream();
        let mut sets = set_srv.receive_request_stream();
        let mut atomics = atomic_srv.receive_request_stream();
        // A request that cannot be read, or an answer that cannot be sent, is the client's
        // loss: the services go on.
        loop {
            futures::select! {
                r = lists.select_next_some() => if let Ok((id, req)) = r {
                    let result = list(params, &req);
                    let _ = list_srv.async_send_response(id, rcl::ListParametersResponse { result }).await;
                },
                r = gets.select_next_some() => if let Ok((id, req)) = r {
                    let values = get(params, &req.names);
                    let _ = get_srv.async_send_response(id, rcl::GetParametersResponse { values }).await;
                },
                r = typeqs.select_next_some() => if let Ok((id, req)) = r {
                    let values = types(params, &req.names);
                    let _ = types_srv.async_send_response(id, rcl::GetParameterTypesResponse { values }).await;
                },
                r = describes.select_next_some() => if let Ok((id, req)) = r {
                    let values = describe(params, &req.names);
                    let _ = describe_srv.async_send_response(id, rcl::DescribeParametersResponse { values }).await;
                },
                r = sets.select_next_some() => if let Ok((id, req)) = r {
                    let results = req.parameter.iter().map(|_| refusal()).collect();
                    let _ = set_srv.async_send_response(id, rcl::SetParametersResponse { results }).await;
                },
                r = atomics.select_next_some() => if let Ok((id, _)) = r {
                    let result = refusal();
                    let _ = atomic_srv.async_send_response(id, rcl::SetParametersAtomicallyResponse { result }).await;
                },
                complete => break,
            }
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Vec<(String, Param)> {
        vec![
            (
                "scenario".into(),
                Param::String("scenarios/example2.toml".into()),
            ),
            ("t_final".into(), Param::Double(5.5)),
            ("graph_every".into(), Param::Integer(10)),
            ("no_respawn".into(), Param::Bool(true)),
            (
                "ids".into(),
                Param::StringArray(vec!["1".into(), "2".into()]),
            ),
        ]
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn list_gives_every_name_or_those_under_a_prefix() {
        let p = params();
        let all = rcl::ListParametersRequest {
            prefixes: Vec::new(),
            depth: 0,
        };
        assert_eq!(
            list(&p, &all).names,
            ["scenario", "t_final", "graph_every", "no_respawn", "ids"]
        );
        let some = rcl::ListParametersRequest {
            prefixes: names(&["t_final", "t"]),
            depth: 0,
        };
        assert_eq!(list(&p, &some).names, ["t_final"]);
    }

    #[test]
    fn get_types_and_describe_answer_each_name_unknown_ones_not_set() {
        let p = params();
        let asked = names(&[
            "t_final",
            "graph_every",
            "no_respawn",
            "ids",
            "scenario",
            "nope",
        ]);
        let values = get(&p, &asked);
        assert_eq!(values[0].double_value, 5.5);
        assert_eq!(values[1].int_value, 10);
        assert!(values[2].boolean_value);
        assert_eq!(values[3].string_array, ["1", "2"]);
        assert_eq!(values[4].string_value, "scenarios/example2.toml");
        use raw::ParameterType as T;
        assert_eq!(
            types(&p, &asked),
            [
                T::DOUBLE,
                T::INTEGER,
                T::BOOL,
                T::STRING_ARRAY,
                T::STRING,
                T::NOT_SET
            ]
        );
        let d = describe(&p, &asked[..1]);
        assert!(d[0].read_only && d[0].r#type == T::DOUBLE);
        assert_eq!(d[0].description, "the --t-final flag");
        assert!(!refusal().successful);
    }
}
