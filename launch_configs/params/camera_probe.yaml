# ROS 2 params file for a synthetic camera (image_probe in publish mode).
/**/camera:
  ros__parameters:
    mode: publish
    width: 640
    height: 480
    encoding: rgb8
    rate_hz: 30.0
    duration_s: 30.0
    frame_id: camera_link
