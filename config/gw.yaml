# GW signal through the chain: the reference galactic binary RX J0806.3+1527 added to the
# interferometers before TDI, and results/gw.csv (docs/stages.md, section 10; docs/physics.md).
#   snakemake results/gw.csv --cores 1 --configfile config/gw.yaml   # the gw table alone
gw:
  enabled: true
