"""PyTorch PVRED <-> model file (.npz). The writer itself is pvred_blender.core.modelfile.save_model."""
import numpy as np
import torch

from pvred_blender.core import modelfile
from pvred_blender.core.errors import PVREDError

from .network import PVRED


def export(module, path, skeleton, qt, observed, predicted, training, validation, float16=False, name=None):
    module = getattr(module, "module", module)  # unwrap DistributedDataParallel
    weights = {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()}
    cols = skeleton.pose_columns.tolist()
    meta = {
        "name": name or skeleton.name,
        "architecture": "pvred",
        "switches": {"velocity": module.use_velocity, "position": module.use_position, "qt": bool(qt)},
        "hidden_size": module.hidden_size,
        "pose_dim": module.pose_dim,
        "dropout": module.dropout.p,
        "input_columns": cols,
        "output_columns": cols,
        "fps": 25,
        "observed_length": observed,
        "predicted_length": predicted,
        "skeleton": skeleton.to_dict(),
        "training": training,
        "validation": validation,
    }
    return modelfile.save_model(path, weights, meta, dtype="float16" if float16 else "float32")


def module_from_model(model_file, dropout=None):
    """A PVRED module holding a model file's weights (for --init and the engine tests)."""
    m = model_file.meta
    net = PVRED(m["pose_dim"], m["hidden_size"], m["switches"]["velocity"], m["switches"]["position"],
                m.get("dropout", 0.2) if dropout is None else dropout, m["observed_length"])
    state = {k: torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in model_file.weights.items()}
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise PVREDError(f"{model_file.path}: weights do not match the network ({missing or unexpected})")
    return net


def torch_predictor(net, columns, device="cpu"):
    """predict(observed (W, M, columns), n) -> (W, n, columns) with the torch module in eval mode."""
    columns = np.asarray(columns)

    def predict(observed, n_future):
        was_training = net.training
        net.eval()
        with torch.no_grad():
            x = torch.as_tensor(observed[:, :, columns], dtype=torch.float32, device=device)
            pred = net(x, n_future).cpu().numpy().astype(np.float64)
        net.train(was_training)
        out = np.repeat(observed[:, -1:], n_future, axis=1).astype(np.float64)
        out[:, :, columns] = pred
        return out
    return predict
