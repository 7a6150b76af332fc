//! The parameter services that `ros2 param list/get/set` use, called over DDS against a running
//! navid node with ros2-client's service client (the same rcl_interfaces services and types).

use std::process::Stdio;
use std::time::Duration;

use navid_e2e::{bin, ros_command};
use navid_ros::context::{create_context, DdsEnvironment};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::{Message, Name, NodeName, NodeOptions, ServiceMapping, ServiceTypeName};

const DOMAIN: u16 = 13;

async fn call<Req, Resp>(node: &mut ros2_client::Node, service: &str, type_name: &str, request: Req) -> Resp
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    let qos = navid_ros::qos::reliable(10);
    let client = node
        .create_client::<Req, Resp>(
            ServiceMapping::Enhanced,
            &Name::new("/param_target", service).unwrap(),
            &ServiceTypeName::new("rcl_interfaces", type_name),
            qos.clone(),
            qos,
        )
        .unwrap();
    tokio::time::timeout(Duration::from_secs(30), client.wait_for_service(node)).await.expect("service never appeared");
    // A request written in the instant before the server's reader matched the client's writer
    // is lost (volatile durability), as with any DDS service: ask again, as ros2 param would be
    // run again. A real failure still fails after the third try.
    for attempt in 1..=3 {
        match tokio::time::timeout(Duration::from_secs(5), client.async_call_service(request.clone())).await {
            Ok(response) => return response.expect("service call failed"),
            Err(_) => eprintln!("{service}: no response within 5 s (attempt {attempt})"),
        }
    }
    panic!("{service}: no response to three requests");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn list_get_and_refused_set_work_like_ros2_param() {
    let mut target = ros_command(&bin("image_probe"), DOMAIN)
        .args([
            "--ros-args",
            "-r",
            "__node:=param_target",
            "-p",
            "mode:=receive",
            "-p",
            "duration_s:=60.0",
            "-p",
            "width:=320",
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();

    let context = create_context(&DdsEnvironment { domain_id: DOMAIN, localhost_only: true }).unwrap();
    let mut node =
        context.new_node(NodeName::new("/", "param_client").unwrap(), NodeOptions::new().enable_rosout(false)).unwrap();
    let spinner = node.spinner().unwrap();
    tokio::spawn(spinner.spin());

    let listed: ListParametersResponse =
        call(&mut node, "list_parameters", "ListParameters", ListParametersRequest { prefixes: vec![], depth: 0 })
            .await;
    for name in ["width", "height", "rate_hz", "mode", "use_sim_time", "qos"] {
        assert!(listed.result.names.iter().any(|n| n == name), "{name} not in {:?}", listed.result.names);
    }

    let got: GetParametersResponse = call(
        &mut node,
        "get_parameters",
        "GetParameters",
        GetParametersRequest { names: vec!["width".into(), "mode".into()] },
    )
    .await;
    assert_eq!(got.values[0].int_value, 320);
    assert_eq!(got.values[1].string_value, "receive");

    let set: SetParametersResponse = call(
        &mut node,
        "set_parameters",
        "SetParameters",
        SetParametersRequest {
            parameter: vec![raw::Parameter {
                name: "width".into(),
                value: ros2_client::ParameterValue::Integer(64).into(),
            }],
        },
    )
    .await;
    assert!(!set.results[0].successful, "a running navid node must refuse a parameter change");
    assert!(set.results[0].reason.contains("start-up"), "{}", set.results[0].reason);

    let _ = target.kill();
    let _ = target.wait();
}
