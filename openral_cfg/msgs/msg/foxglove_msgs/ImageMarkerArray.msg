# Foxglove draws these over an image (its Image panel annotations).
visualization_msgs/ImageMarker[] markers
