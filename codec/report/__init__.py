"""What the commands need to measure and show a stream: ``fc-report`` (bitrate by component,
PSNR/SSIM and, with the ``[report]`` extra, VMAF), ``fc-inspect`` (the packet listing), the
side-by-side video and ``fc-synth``'s synthetic clips.  Nothing in the encoder or the decoder
imports it."""
