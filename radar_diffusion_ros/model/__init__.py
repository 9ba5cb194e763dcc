"""The learning method: U-Net, EDM teacher, consistency distillation, ONNX export, onnxruntime runner.

``runner`` and ``sampling`` need only numpy and onnxruntime; the other modules need torch.
"""
