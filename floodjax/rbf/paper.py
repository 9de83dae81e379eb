"""The values of the paper's §2 (Murashige, Yamada & Aihara 2000) that the RBF examples,
the command line and the docs print beside floodjax's. Exponents are per sample
(Δt = 0.05 s), read so that the data spectrum (Fig. 4, Sano–Sawada) and the model
spectrum (Fig. 7) are in the same units (see docs/rbf.md)."""

#: settings of Figs 5–7 (Fig. 5 caption; §2b)
DIM = 4
LAG = 7
N_CENTRES = 200
N_TRAIN = 1000
SMOOTHING = 0.01
FREE_RUN = 3000
SAMPLING_INTERVAL = 0.05  # s
#: Fig. 4: the spectrum of the data (Sano–Sawada, 35 neighbours) and its Lyapunov dimension
DATA_SPECTRUM = (0.0118, 0.000378, -0.0580, -0.205)
DATA_DIMENSION = 2.20
#: Fig. 7: the spectrum of the RBF network and its Lyapunov dimension
MODEL_SPECTRUM = (0.0123, 0.00485, -0.109, -0.405)
MODEL_DIMENSION = 2.16
#: Fig. 3: correlation dimension (Judd's estimator) between these values
CORRELATION_DIMENSION = (2.24, 2.27)
#: Fig. 6: "an appropriate predictor for ... the short-term future of about 200 steps"
USEFUL_PREDICTION_STEPS = 200
