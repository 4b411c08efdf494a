"""Speech audio for the model: decoding any file to 16 kHz mono (``decode``) and the mel front-end (``mel``)."""
