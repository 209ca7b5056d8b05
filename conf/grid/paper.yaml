# The paper's 30 sizes (Tables conf_nn, conf_pqc): 10 NN, 10 PQC-1, 10 PQC-3, as conf/model/ files.
# Sweeps place it in their grid: `- /grid@hydra.sweeper.params: paper` in the defaults list.
+model: nn-8x8,nn-16x8,nn-16x16,nn-32x16,nn-32x32,nn-64x32,nn-64x64,nn-128x64,nn-128x128,nn-256x128,pqc1-L12,pqc1-L15,pqc1-L18,pqc1-L21,pqc1-L24,pqc1-L27,pqc1-L30,pqc1-L33,pqc1-L36,pqc1-L39,pqc3-L8,pqc3-L10,pqc3-L12,pqc3-L14,pqc3-L16,pqc3-L18,pqc3-L20,pqc3-L22,pqc3-L24,pqc3-L26
