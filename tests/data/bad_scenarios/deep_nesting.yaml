# expect: nesting is deeper than 32 levels; refused
# at: 36:33
name: x
description:
 k2:
  k3:
   k4:
    k5:
     k6:
      k7:
       k8:
        k9:
         k10:
          k11:
           k12:
            k13:
             k14:
              k15:
               k16:
                k17:
                 k18:
                  k19:
                   k20:
                    k21:
                     k22:
                      k23:
                       k24:
                        k25:
                         k26:
                          k27:
                           k28:
                            k29:
                             k30:
                              k31:
                               k32:
                                k33:
                                 k34:
                                  k35:
                                   k36:
                                    k37:
                                     k38:
                                      k39:
                                       k40:
                                        end: 1
