import csv,sys,math,os
def stat(rows,k):
    v=[float(r[k]) for r in rows]
    n=len(v); nb=10; m=sum(v)/n
    bs=[sum(v[i*n//nb:(i+1)*n//nb])/len(v[i*n//nb:(i+1)*n//nb]) for i in range(nb)]
    bm=sum(bs)/nb; e=math.sqrt(sum((b-bm)**2 for b in bs)/(nb-1)/nb)
    return m,e
print("run | S2 | θ (°) | φ | Z | −σxy/P")
for d in sys.argv[1:]:
    if not os.path.exists(d+'/summary.json'): continue
    rows=list(csv.DictReader(open(d+'/timeseries.csv')))
    sel=[r for r in rows if 20<=float(r['accumulated_strain'])<=40]
    out=[d]
    for k,f in [('nematic_order','%.3f ± %.3f'),('mean_angle_deg','%.1f ± %.1f'),('packing_fraction','%.4f ± %.4f'),('contact_number','%.2f ± %.2f')]:
        out.append(f%stat(sel,k))
    m,e=stat(sel,'sigma_xy'); out.append('%.3f ± %.3f'%(-m,e))
    print(' | '.join(out))
