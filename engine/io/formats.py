"""The names of the formats motionscope reads, as plain Python.

A command line offers them (``--input-format``, ``--bvh-scale``) without importing the
readers, numpy or torch, so ``motionscope --help`` starts in a blink.
"""

#: Values of ``input_format`` (``auto`` detects). ``joints``: a joint npz with explicit
#: ``joint_ids`` that are none of the three fixed layouts (e.g. from a BVH).
INPUT_FORMATS = ("auto", "params", "amass", "smplx85", "smplx55", "smplx28", "humanml22", "joints", "bvh")

#: CMU BVH length unit in metres (the CMU skeleton's unit is 1/0.45 inch).
CMU_SCALE = 0.056444

#: The ``format`` entry of a token file (``engine.tokenizer.codec.save_tokens``); the motion
#: readers recognise it to say what such a file is.
TOKEN_FILE_FORMAT = "motionscope-tokens"
