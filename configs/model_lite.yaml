# The CPU profile trained here: 320x96 input, half-width ResNet-18 encoders and decoders.
base: lite
